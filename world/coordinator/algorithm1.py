"""The coordinator's side of Algorithm 1: NA, the mode switch, jamming and the stop.

The coordinator only publishes goals; it never commands a single subunit's η. Each tick
it computes α and NA from the tracked poses and broadcasts what lifters should do and
whether to jam. Also here: f_active, eq (12), the failure metric.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bcsr.agents import paper, policy
from bcsr.agents.alignment import LifterBehaviour, normalised_alignment


def centre_of_geometry(positions_m: ArrayLike) -> np.ndarray:
    """The robot's centre: the mean of its subunits' positions."""
    positions = np.asarray(positions_m, dtype=float).reshape(-1, 2)
    return positions.sum(axis=0) / len(positions)  # faster than mean() on small arrays


def target_direction_rad(positions_m: ArrayLike, target_m: ArrayLike) -> float:
    """α: the direction from the robot's centre of geometry to the target (Fig 3b)."""
    centre = centre_of_geometry(positions_m)
    return policy.target_direction_rad(
        centre.tolist(), np.asarray(target_m, dtype=float).tolist()
    )


def target_reached(
    positions_m: ArrayLike,
    target_m: ArrayLike,
    stop_distance_m: float = paper.STOP_DISTANCE_M,
) -> bool:
    """Algorithm 1, line 7: done when any subunit is within 15 cm of the target."""
    offsets = np.asarray(positions_m, float).reshape(-1, 2) - np.asarray(
        target_m, float
    )
    return bool(np.min(np.hypot(offsets[:, 0], offsets[:, 1])) <= stop_distance_m)


def active_driving_fraction(
    headings_rad: ArrayLike, target_direction: float, active: ArrayLike
) -> float:
    """f_active = Σ_active |cos x_i| / Σ_all |cos x_i|, eq (12)."""
    weight = np.abs(np.cos(np.asarray(headings_rad, dtype=float) - target_direction))
    total = float(weight.sum())
    if total == 0.0:
        return 0.0
    return float(weight[np.asarray(active, dtype=bool)].sum() / total)


@dataclass(frozen=True)
class TrackingOptions:
    """What the user switched on for a tracking task."""

    align: bool = False
    jam: bool = False
    rock: bool = False
    na_desired: float = paper.NORMALISED_ALIGNMENT_DESIRED_SIMULATION


@dataclass(frozen=True)
class ModeDecision:
    """One tick of Algorithm 1: NA, what lifters do, and whether the pumps run."""

    normalised_alignment: float
    lifters: LifterBehaviour
    jam: bool


def algorithm1_mode(
    headings_rad: ArrayLike,
    target_direction: float,
    options: TrackingOptions,
    jammed_already: bool,
) -> ModeDecision:
    """Algorithm 1, lines 8-16, for one tick.

    NA < NA_desired: lifters drive forward if alignment is on (line 10).
    NA ≥ NA_desired: lifters vibrate, and jamming is switched on if included (lines
    12-13). Jamming then stays on: it was switched on to preserve the aligned shape,
    and NA that dips below NA_desired under a jammed shape is noise, not a reason to
    soften. In a corridor the lifters rock at 0.2 Hz instead (§III-A-b).
    """
    na = normalised_alignment_of(headings_rad, target_direction)
    aligned = na >= options.na_desired
    jam = jammed_already or (options.jam and aligned)
    if options.rock:
        lifters: LifterBehaviour = "rock"
    elif options.align and not aligned and not jam:
        lifters = "align"
    else:
        lifters = "vibrate"
    return ModeDecision(normalised_alignment=na, lifters=lifters, jam=jam)


def normalised_alignment_of(headings_rad: ArrayLike, target_direction: float) -> float:
    """NA, eq (7), from absolute headings and α."""
    relative = np.asarray(headings_rad, dtype=float) - target_direction
    return normalised_alignment(relative.tolist())

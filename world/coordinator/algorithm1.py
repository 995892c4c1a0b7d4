"""The coordinator's side of Algorithm 1: NA, the mode switch, jamming and the stop.

The coordinator only publishes goals; it never commands a single subunit's η. Each tick
it computes α and NA from the tracked poses and broadcasts what lifters should do and
whether to jam. Also here: f_active, eq (12), the failure metric.
"""

import math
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


CIRCLE_ALIGNMENT = 2.0 / math.pi
"""NA, eq (7), of the unstretched circle, averaged over its rotation: 2/π for every N
(each term |cos x_i| averages to 2/π over a turn)."""


def line_alignment(subunit_count: int) -> float:
    """NA, eq (7), of the loop flattened into a line, its two rows facing ±t̂: (N − 2)/N.

    With the ~90° bending limit each end of the line turns by π over two hinges, so
    each tip is one side-on subunit and the other N − 2 face ±t̂
    (``bcsr.world.physics.layout.line_turning``). The most a stretched loop aligns.
    """
    return (subunit_count - 2) / subunit_count


def alignment_scale(subunit_count: int) -> float:
    """How much of the prototype's stretch the switch asks of N subunits: in (0, 1].

    ``min(geometric, soft)``, both 1 at the paper's N = 12 (derivation in
    ``na_threshold``):

    - geometric = (line(N) − 2/π) / (line(12) − 2/π): the room a loop of N has between
      its circle and its line; below 1 for N < 12 (at N = 6 there is little room: a
      hexagon at its best rotation is as aligned as the line, 2/3);
    - soft = (12 / N)²: how much of that a soft loop holds; below 1 for N > 12.
    """
    if subunit_count < 6:
        raise ValueError(
            f"the alignment switch needs at least 6 subunits, got {subunit_count}"
        )
    reference = paper.SUBUNIT_COUNT_PROTOTYPE
    geometric = (line_alignment(subunit_count) - CIRCLE_ALIGNMENT) / (
        line_alignment(reference) - CIRCLE_ALIGNMENT
    )
    soft = (reference / subunit_count) ** 2
    return min(geometric, soft, 1.0)


def na_threshold(na_desired: float, subunit_count: int) -> float:
    """The NA at which Algorithm 1 switches (lines 9-13) for a loop of N subunits.

    ``na_desired`` is NA_desired as the paper gives it, for its N = 12 (0.8 in its
    simulation, 0.75 in its experiments). It is kept as the same fraction of the way
    from the unstretched circle toward the stretch the loop can reach, so
    NA_th(N) = 2/π + (NA_desired − 2/π) · s(N), with s = ``alignment_scale``:

    1. Eq (7) of a convex loop is NA = 2 W / L in the continuum limit: W its extent
       across t̂, L = N × 18 cm its perimeter (∮|n·t̂| ds = 2 W). The circle gives 2/π
       at every N; alignment raises W.
    2. Fully stretched, the loop is the line: NA = (N − 2)/N (``line_alignment``,
       5/6 at N = 12). The paper's 0.8 is then 0.83 of the way from 2/π to the line.
       Up to N ≈ 16 the alignment law does reach the line (about 0.75, 0.79, 0.84 and
       0.86 at N = 8, 10, 12, 16), so below 12 the switch keeps that fraction of the
       loop's own gap: s = (line(N) − 2/π) / (line(12) − 2/π).
    3. Above that a soft loop does not get there: the pushers of its rear row buckle
       it inward (a kidney shape) before the lifters pull it out, and NA peaks at about
       0.73, 0.72, 0.69 and 0.68 at N = 20, 24, 48 and 96, about 2/π + 0.4/√N. A row
       of the stretched loop is N/2 subunits long, and a slender row buckles at a load
       that falls with the square of its length (Euler), so the stretch the soft loop
       holds, relative to the prototype's, falls as s = (12/N)². This is conservative
       against the √N decay measured, which leaves margin for the physics' details.

    At N = 12 both branches are 1 and NA_th = NA_desired exactly; s ≤ 1 elsewhere, so
    NA_th lies between 2/π and NA_desired. For NA_desired = 0.8: 0.66, 0.73, 0.77,
    0.80, 0.73, 0.70, 0.68, 0.65, 0.64 at N = 6, 8, 10, 12, 16, 20, 24, 48, 96. At
    N = 6 a circle's NA depends on its rotation (0.58 to 0.67, against a line of 0.67):
    from its worst rotations the law gains only about 0.07, so a run may arrive before
    it switches (one initial rotation in 20), tracking with its lifters driving.
    """
    scale = alignment_scale(subunit_count)
    # Written from na_desired so that s = 1 gives na_desired bit for bit.
    return na_desired - (na_desired - CIRCLE_ALIGNMENT) * (1.0 - scale)


@dataclass(frozen=True)
class TrackingOptions:
    """What the user switched on for a tracking task.

    ``na_desired`` is NA_desired at the paper's N = 12; ``algorithm1_mode`` scales it
    to the loop's size with ``na_threshold``.
    """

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

    NA_desired (``options.na_desired``) is the paper's, for N = 12; the loop's N (the
    number of headings) scales it to the switch ``na_threshold`` (equal at N = 12).
    NA < threshold: lifters drive forward if alignment is on (line 10).
    NA ≥ threshold: lifters vibrate, and jamming is switched on if included (lines
    12-13). Jamming then stays on: it was switched on to preserve the aligned shape,
    and NA that dips below the threshold under a jammed shape is noise, not a reason to
    soften. In a corridor the lifters rock at 0.2 Hz instead (§III-A-b).
    """
    na = normalised_alignment_of(headings_rad, target_direction)
    threshold = na_threshold(options.na_desired, np.size(headings_rad))
    aligned = na >= threshold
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

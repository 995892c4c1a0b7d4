"""Normalised alignment, eq (7), and what lifters do instead of vibrating.

A lifter (η = 0 from tracking) has three behaviours in the paper:
- vibrate (plain tracking, Algorithm 1 once NA ≥ NA_desired);
- drive forward while NA < NA_desired, which stretches the loop across the direction of
  travel so more subunits face the target (§III-A-a, Fig 3d);
- rock forward and backward at 0.2 Hz in a corridor so the loop does not wedge
  (§III-A-b, Fig 3e).
"""

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents import paper

LifterBehaviour = Literal["vibrate", "align", "rock"]
LIFTER_BEHAVIOURS: tuple[LifterBehaviour, ...] = ("vibrate", "align", "rock")


def normalised_alignment(relative_heading_rad: ArrayLike) -> float:
    """NA = Σ|cos x_i| / N, eq (7): 1 if every subunit faces ±t̂, 0 if all side-on."""
    x = np.asarray(relative_heading_rad, dtype=float)
    if x.size == 0:
        raise ValueError("normalised alignment needs at least one subunit")
    return float(np.abs(np.cos(x)).sum() / x.size)


def rocking_eta(
    time_s: ArrayLike, frequency_hz: float = paper.ROCKING_FREQUENCY_HZ
) -> NDArray[np.int8]:
    """The rocking lifter's η at time t: +1 for the first half of each period, −1 after.

    At 0.2 Hz the period is 5 s. Every subunit reads the same world clock, so all
    lifters rock in phase without talking to each other.
    """
    phase = np.mod(np.asarray(time_s, dtype=float) * frequency_hz, 1.0)
    return np.where(phase < 0.5, 1, -1).astype(np.int8)


def lifter_eta(behaviour: LifterBehaviour, time_s: ArrayLike = 0.0) -> NDArray[np.int8]:
    """η of a subunit whose tracking role is lifter, for the given behaviour."""
    if behaviour == "vibrate":
        return np.zeros_like(np.asarray(time_s, dtype=float), dtype=np.int8)
    if behaviour == "align":
        return np.ones_like(np.asarray(time_s, dtype=float), dtype=np.int8)
    if behaviour == "rock":
        return rocking_eta(time_s)
    raise ValueError(
        f"unknown lifter behaviour {behaviour!r}; expected one of {LIFTER_BEHAVIOURS}"
    )

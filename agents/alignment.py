"""Normalised alignment, eq (7), and what lifters do instead of vibrating.

A lifter (η = 0 from tracking) has three behaviours in the paper:
- vibrate (plain tracking, Algorithm 1 once NA ≥ NA_desired);
- drive forward while NA < NA_desired, which stretches the loop across the direction of
  travel so more subunits face the target (§III-A-a, Fig 3d);
- rock forward and backward at 0.2 Hz in a corridor so the loop does not wedge
  (§III-A-b, Fig 3e).

Plain Python, no numpy: these run in every agent process (see ``bcsr.agents.tracking``).
"""

import math
from collections.abc import Iterable
from typing import Literal

from bcsr.agents import paper

LifterBehaviour = Literal["vibrate", "align", "rock"]
LIFTER_BEHAVIOURS: tuple[LifterBehaviour, ...] = ("vibrate", "align", "rock")


def normalised_alignment(relative_heading_rad: Iterable[float]) -> float:
    """NA = Σ|cos x_i| / N, eq (7): 1 if every subunit faces ±t̂, 0 if all side-on."""
    values = [abs(math.cos(x)) for x in relative_heading_rad]
    if not values:
        raise ValueError("normalised alignment needs at least one subunit")
    return math.fsum(values) / len(values)


def rocking_eta(time_s: float, frequency_hz: float = paper.ROCKING_FREQUENCY_HZ) -> int:
    """The rocking lifter's η at time t: +1 for the first half of each period, −1 after.

    At 0.2 Hz the period is 5 s. Every subunit reads the same world clock, so all
    lifters rock in phase without talking to each other.
    """
    phase = (time_s * frequency_hz) % 1.0
    return 1 if phase < 0.5 else -1


def lifter_eta(behaviour: LifterBehaviour, time_s: float = 0.0) -> int:
    """η of a subunit whose tracking role is lifter, for the given behaviour."""
    if behaviour == "vibrate":
        return 0
    if behaviour == "align":
        return 1
    if behaviour == "rock":
        return rocking_eta(time_s)
    raise ValueError(
        f"unknown lifter behaviour {behaviour!r}; expected one of {LIFTER_BEHAVIOURS}"
    )

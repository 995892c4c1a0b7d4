"""Target tracking: whether a subunit pulls, pushes or lifts, eqs (1)-(6).

Pure functions of one subunit's numbers, in plain Python: an agent process imports no
numpy (it would cost 14 MB per process), and the in-process simulator calls the same
functions once per subunit, so both run the very same arithmetic.

Notation as in the paper: ``relative_heading_rad`` is x_i = θ_i − α, the subunit's
heading measured from the direction α from the robot's centre of geometry to the target.
η_i ∈ {−1, 0, +1} drives the wheg backward, stows it and vibrates, or drives it forward.
"""

import math
from typing import Literal

from bcsr.agents import paper

TrackingCost = Literal["linearised", "exact"]
"""Which cost decides the role: the paper's linearisation, eq (5), or eq (4) itself."""

TRACKING_COSTS: tuple[TrackingCost, ...] = ("linearised", "exact")


def subunit_cost_exact(
    eta: int,
    relative_heading_rad: float,
    traction_n: float = paper.WHEG_TRACTION_N,
    vibrating_friction_n: float = paper.VIBRATING_FRICTION_N,
) -> float:
    """One subunit's cost J_i of eq (3), with f_i from eq (1) and f_k,i from eq (2).

    J_i = |f_i·n̂| − f_i·t̂ + f_k,i·t̂
        = |η f_w sin x| − η f_w cos x + (1 − |η|) f_k.

    Summed over i with the paper's assumption η_i cos x_i ≥ 0 this is eq (4).
    """
    x = relative_heading_rad
    return (
        abs(eta * traction_n * math.sin(x))
        - eta * traction_n * math.cos(x)
        + (1 - abs(eta)) * vibrating_friction_n
    )


def subunit_cost_linearised(
    eta: int,
    relative_heading_rad: float,
    traction_n: float = paper.WHEG_TRACTION_N,
    vibrating_friction_n: float = paper.VIBRATING_FRICTION_N,
) -> float:
    """One subunit's term of eq (5): −|η| f_w cos(2x) + (1 − |η|) f_k.

    It depends on |η| only; the sign of a puller is fixed separately by η cos x ≥ 0.
    """
    magnitude = abs(eta)
    return (
        -magnitude * traction_n * math.cos(2.0 * relative_heading_rad)
        + (1 - magnitude) * vibrating_friction_n
    )


def is_puller(
    relative_heading_rad: float,
    cost: TrackingCost = "linearised",
    traction_n: float = paper.WHEG_TRACTION_N,
    vibrating_friction_n: float = paper.VIBRATING_FRICTION_N,
) -> bool:
    """Whether |η_i| = 1 minimises the subunit's cost, eq (6).

    Linearised, eq (5): puller iff cos(2x) ≥ −f_k/f_w (the paper's closed form).
    Exact, eq (4): puller iff |cos x| − |sin x| ≥ −f_k/f_w.
    Ties go to pulling, as the paper's "≤" does.
    """
    x = relative_heading_rad
    threshold = -vibrating_friction_n / traction_n
    if cost == "linearised":
        return math.cos(2.0 * x) >= threshold
    if cost == "exact":
        return abs(math.cos(x)) - abs(math.sin(x)) >= threshold
    raise ValueError(
        f"unknown tracking cost {cost!r}; expected one of {TRACKING_COSTS}"
    )


def puller_direction(relative_heading_rad: float) -> int:
    """The sign of a puller's η from η cos x ≥ 0 (§III-A-2).

    Front subunits (cos x > 0) drive forward; rear ones drive backward and push. A
    subunit exactly side-on (cos x = 0) drives forward: either sign satisfies the
    condition, and forward is the wheg's natural direction.
    """
    return 1 if math.cos(relative_heading_rad) >= 0.0 else -1


def tracking_eta(
    relative_heading_rad: float,
    cost: TrackingCost = "linearised",
    traction_n: float = paper.WHEG_TRACTION_N,
    vibrating_friction_n: float = paper.VIBRATING_FRICTION_N,
) -> int:
    """η_i for target tracking without alignment: ±1 for pullers, 0 for lifters.

    The closed-form minimiser of eq (6) (with eq (5) by default, or eq (4)).
    """
    if is_puller(relative_heading_rad, cost, traction_n, vibrating_friction_n):
        return puller_direction(relative_heading_rad)
    return 0

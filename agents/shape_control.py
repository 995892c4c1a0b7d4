"""Shape formation: each subunit drives along its heading toward its desired position.

Eqs (8)-(11). With d_i the displacement from subunit i to its desired position and
c_i = |d_i| cos(∠d_i − θ_i) its projection on the heading, the minimiser of eq (10) over
η_i ∈ {−1, 0, 1} is η_i = sign(c_i) when |c_i| > ||V||_max·δt / 2 = 2 cm, else 0.

Plain Python, no numpy: these run in every agent process (see ``bcsr.agents.tracking``).
"""

import math
from collections.abc import Sequence

from bcsr.agents import paper

STEP_LENGTH_M = paper.WHEG_SPEED_MPS * paper.SHAPE_TIME_STEP_S
"""||V̄_i||_max δt = 4 cm, the paper's upper bound on one step's travel (§III-B)."""

Point = Sequence[float]


def heading_projection_m(
    position_m: Point, heading_rad: float, desired_position_m: Point
) -> float:
    """c_i = |ΔX_i,d| cos(∠ΔX_i,d − θ_i), in metres.

    The error to the desired position along the heading; positive ahead of the subunit.
    """
    dx = desired_position_m[0] - position_m[0]
    dy = desired_position_m[1] - position_m[1]
    return dx * math.cos(heading_rad) + dy * math.sin(heading_rad)


def shape_cost(
    eta: int,
    position_m: Point,
    heading_rad: float,
    desired_position_m: Point,
    step_length_m: float = STEP_LENGTH_M,
) -> float:
    """One subunit's term of eq (10): ||X_i,d − X_i,k+1||² after a step of η·4 cm."""
    x = position_m[0] + eta * step_length_m * math.cos(heading_rad)
    y = position_m[1] + eta * step_length_m * math.sin(heading_rad)
    return (desired_position_m[0] - x) ** 2 + (desired_position_m[1] - y) ** 2


def shape_eta(
    position_m: Point,
    heading_rad: float,
    desired_position_m: Point,
    step_length_m: float = STEP_LENGTH_M,
) -> int:
    """η_i for shape formation, eq (11): sign(c_i) if |c_i| > step/2, else 0."""
    projection = heading_projection_m(position_m, heading_rad, desired_position_m)
    if abs(projection) <= step_length_m / 2.0:
        return 0
    return 1 if projection > 0 else -1

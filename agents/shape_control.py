"""Shape formation: each subunit drives along its heading toward its desired position.

Eqs (8)-(11). With d_i the displacement from subunit i to its desired position and
c_i = |d_i| cos(∠d_i − θ_i) its projection on the heading, the minimiser of eq (10) over
η_i ∈ {−1, 0, 1} is η_i = sign(c_i) when |c_i| > ||V||_max·δt / 2 = 2 cm, else 0.
"""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents import paper

STEP_LENGTH_M = paper.WHEG_SPEED_MPS * paper.SHAPE_TIME_STEP_S
"""||V̄_i||_max δt = 4 cm, the paper's upper bound on one step's travel (§III-B)."""


def heading_projection_m(
    position_m: ArrayLike, heading_rad: ArrayLike, desired_position_m: ArrayLike
) -> NDArray[np.float64]:
    """c_i = |ΔX_i,d| cos(∠ΔX_i,d − θ_i): the error to the desired position along θ_i.

    Positions are (..., 2) arrays in metres; the result has the leading shape.
    """
    displacement = np.asarray(desired_position_m, float) - np.asarray(position_m, float)
    heading = np.asarray(heading_rad, dtype=float)
    return displacement[..., 0] * np.cos(heading) + displacement[..., 1] * np.sin(
        heading
    )


def shape_cost(
    eta: ArrayLike,
    position_m: ArrayLike,
    heading_rad: ArrayLike,
    desired_position_m: ArrayLike,
    step_length_m: float = STEP_LENGTH_M,
) -> NDArray[np.float64]:
    """One subunit's term of eq (10): ||X_i,d − X_i,k+1||² after a step of η·4 cm."""
    eta = np.asarray(eta, dtype=float)
    heading = np.asarray(heading_rad, dtype=float)
    step = (eta * step_length_m)[..., None] * np.stack(
        [np.cos(heading), np.sin(heading)], axis=-1
    )
    after = np.asarray(position_m, float) + step
    return np.sum((np.asarray(desired_position_m, float) - after) ** 2, axis=-1)


def shape_eta(
    position_m: ArrayLike,
    heading_rad: ArrayLike,
    desired_position_m: ArrayLike,
    step_length_m: float = STEP_LENGTH_M,
) -> NDArray[np.int8]:
    """η_i for shape formation, eq (11): sign(c_i) if |c_i| > step/2, else 0."""
    projection = heading_projection_m(position_m, heading_rad, desired_position_m)
    moving = np.abs(projection) > step_length_m / 2.0
    return np.where(moving, np.sign(projection), 0).astype(np.int8)

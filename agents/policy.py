"""A subunit's whole decision: from what it knows to its η and its pump switch.

The pure core of the agent process and of the in-process simulator alike. Inputs are
what one subunit can know: its own pose, the world clock and the coordinator's broadcast
goal. Arrays of subunits work too (every law here is elementwise), so the simulator
decides for the whole loop in one call with the same arithmetic as a single agent.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.alignment import LifterBehaviour, lifter_eta
from agents.shape_control import shape_eta
from agents.tracking import TrackingCost, tracking_eta


@dataclass(frozen=True)
class TrackingGoal:
    """The coordinator's broadcast for target tracking (Algorithm 1).

    ``target_direction_rad`` is α, the direction from the robot's centre of geometry to
    the target; ``lifters`` is what lifters do this tick; ``jam`` switches every pump.
    """

    target_direction_rad: float
    lifters: LifterBehaviour = "vibrate"
    jam: bool = False
    cost: TrackingCost = "linearised"


@dataclass(frozen=True)
class ShapeGoal:
    """The coordinator's broadcast for shape formation: where each subunit should be.

    A subunit reads its own row of ``desired_positions_m`` (assigned in loop order).
    """

    desired_positions_m: NDArray[np.float64]  # (N, 2)
    jam: bool = False


def tracking_decision(
    heading_rad: ArrayLike, time_s: float, goal: TrackingGoal
) -> NDArray[np.int8]:
    """η for target tracking: pullers pull or push, lifters follow the goal's behaviour.

    Eqs (5)-(6) (or (4)) pick the role; alignment and rocking change only the lifters.
    """
    relative_heading = np.asarray(heading_rad, dtype=float) - goal.target_direction_rad
    eta = tracking_eta(relative_heading, goal.cost)
    if goal.lifters == "vibrate":
        return eta
    return np.where(eta != 0, eta, lifter_eta(goal.lifters, time_s)).astype(np.int8)


def shape_decision(
    position_m: ArrayLike, heading_rad: ArrayLike, desired_position_m: ArrayLike
) -> NDArray[np.int8]:
    """η for shape formation, eq (11)."""
    return shape_eta(position_m, heading_rad, desired_position_m)


Goal = TrackingGoal | ShapeGoal


def decide(
    subunit_ids: ArrayLike,
    position_m: ArrayLike,
    heading_rad: ArrayLike,
    time_s: float,
    goal: Goal,
) -> NDArray[np.int8]:
    """η of the given subunits under the broadcast goal (one subunit or many)."""
    if isinstance(goal, TrackingGoal):
        return tracking_decision(heading_rad, time_s, goal)
    desired = np.asarray(goal.desired_positions_m)[np.asarray(subunit_ids)]
    return shape_decision(position_m, heading_rad, desired)

"""A subunit's whole decision: from what it knows to its η and its pump switch.

The pure core of the agent process and of the in-process simulator alike: the simulator
calls ``decide`` once per subunit, the agent process once for itself. Inputs are what
one subunit can know: its own pose, the world clock and the coordinator's broadcast
goal.
Plain Python, no numpy (see ``bcsr.agents.tracking``).
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from bcsr.agents.alignment import LifterBehaviour, lifter_eta
from bcsr.agents.shape_control import shape_eta
from bcsr.agents.tracking import TrackingCost, tracking_eta


@dataclass(frozen=True)
class TrackingGoal:
    """The coordinator's broadcast for target tracking (Algorithm 1).

    ``target_m`` is the target; ``lifters`` is what lifters do (Algorithm 1's mode);
    ``jam`` switches every pump. Each subunit turns the target into α, the direction
    from the robot's centre of geometry to the target, with the centre from the
    tracker's frame (``target_direction_rad``).
    """

    target_m: tuple[float, float]
    lifters: LifterBehaviour = "vibrate"
    jam: bool = False
    cost: TrackingCost = "linearised"


@dataclass(frozen=True)
class ShapeGoal:
    """The coordinator's broadcast for shape formation: where each subunit should be.

    A subunit reads its own row of ``desired_positions_m`` (assigned in loop order).
    """

    desired_positions_m: Sequence[Sequence[float]]  # N rows of (x, y)
    jam: bool = False


Goal = TrackingGoal | ShapeGoal


def target_direction_rad(centre_m: Sequence[float], target_m: Sequence[float]) -> float:
    """α: the direction from the robot's centre of geometry to the target (Fig 3b)."""
    return math.atan2(target_m[1] - centre_m[1], target_m[0] - centre_m[0])


def tracking_decision(
    heading_rad: float, time_s: float, goal: TrackingGoal, centre_m: Sequence[float]
) -> int:
    """η for target tracking: pullers pull or push, lifters follow the goal's behaviour.

    Eqs (5)-(6) (or (4)) pick the role; alignment and rocking change only the lifters.
    """
    alpha = target_direction_rad(centre_m, goal.target_m)
    eta = tracking_eta(heading_rad - alpha, goal.cost)
    if eta != 0:
        return eta
    return lifter_eta(goal.lifters, time_s)


def decide(
    subunit_id: int,
    position_m: Sequence[float],
    heading_rad: float,
    time_s: float,
    goal: Goal,
    centre_m: Sequence[float] = (0.0, 0.0),
) -> int:
    """η of one subunit under the broadcast goal.

    ``centre_m`` is the robot's centre of geometry from the tracker's frame (tracking
    needs it for α).
    """
    if isinstance(goal, TrackingGoal):
        return tracking_decision(heading_rad, time_s, goal, centre_m)
    return shape_eta(position_m, heading_rad, goal.desired_positions_m[subunit_id])


def decide_all(
    positions_m: Sequence[Sequence[float]],
    headings_rad: Sequence[float],
    live: Sequence[bool],
    time_s: float,
    goal: Goal,
    centre_m: Sequence[float] = (0.0, 0.0),
) -> list[int]:
    """η of every subunit, 0 for the ones not live: what N agents would answer."""
    return [
        decide(i, position, heading, time_s, goal, centre_m) if alive else 0
        for i, (position, heading, alive) in enumerate(
            zip(positions_m, headings_rad, live, strict=True)
        )
    ]

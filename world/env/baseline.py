"""The paper's controller as a policy: one subunit's observation in, its action out.

It reads only the subunit's own observation (``bcsr.world.env.observation``) and decides
with ``bcsr.agents.policy.decide``, the same function every agent process runs: eqs
(5)-(6) for a tracking role, Algorithm 1's broadcast lifter behaviour (alignment,
rocking), eq (11) for shapes. Before the coordinator's first goal it lifts, as an agent
does.
"""

from numpy.typing import NDArray

from bcsr.agents.policy import ShapeGoal, TrackingGoal, decide
from bcsr.agents.tracking import TrackingCost
from bcsr.world.env.observation import INDEX, lifters_of

LIFT_ACTION = 1
"""The action of η = 0 (actions are η + 1: 0 drives backward, 2 forward)."""

_ORIGIN = (0.0, 0.0)
_AHEAD = (1.0, 0.0)
"""In the subunit's own terms the robot's centre is the origin and the target straight
along +x, so α = 0 and ``decide`` sees the relative heading as the heading."""


def baseline_action(observation: NDArray, cost: TrackingCost = "linearised") -> int:
    """The action (η + 1) the paper's controller takes on ``observation``."""
    if observation[INDEX["goal_received"]] == 0.0:
        return LIFT_ACTION
    time_s = float(observation[INDEX["time_s"]])
    if observation[INDEX["shape_task"]] == 1.0:
        desired = (
            float(observation[INDEX["desired_forward_m"]]),
            float(observation[INDEX["desired_left_m"]]),
        )
        shape = ShapeGoal(desired_positions_m=[desired])
        return decide(0, _ORIGIN, 0.0, time_s, shape) + 1
    goal = TrackingGoal(
        target_m=_AHEAD,
        lifters=lifters_of(observation) or "vibrate",
        jam=observation[INDEX["jam_commanded"]] == 1.0,
        cost=cost,
    )
    heading = float(observation[INDEX["relative_heading_rad"]])
    return decide(0, _ORIGIN, heading, time_s, goal, _ORIGIN) + 1


def baseline_actions(observations: dict[str, NDArray]) -> dict[str, int]:
    """The baseline's action for every agent of a parallel env's observations."""
    return {agent: baseline_action(obs) for agent, obs in observations.items()}

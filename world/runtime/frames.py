"""Between the wire protocol and the tasks: state frames as states, goals as messages.

The coordinator and the PettingZoo env's bus backend both read state frames the way the
tasks read simulation states, and both publish the tasks' goals on the bus.
"""

import numpy as np
from bcsr.agents import protocol
from bcsr.agents.policy import Goal, TrackingGoal
from bcsr.world.physics.simulation import WorldState


def world_state(frame: protocol.StateFrame) -> WorldState:
    """A state frame as the tasks see states."""
    failed = np.zeros(frame.subunit_count, dtype=bool)
    failed[frame.failed] = True
    return WorldState(
        time_s=frame.time_s,
        positions_m=np.column_stack([frame.x_m, frame.y_m]),
        headings_rad=np.array(frame.heading_rad),
        failed=failed,
        jam_level=frame.jam_level,
    )


def goal_message(
    seq: int, state_seq: int, goal: Goal, done: bool
) -> protocol.GoalMessage:
    """The wire form of a task's goal, computed from state frame ``state_seq``."""
    if isinstance(goal, TrackingGoal):
        return protocol.GoalMessage(
            seq=seq,
            state_seq=state_seq,
            task="track",
            jam=goal.jam,
            lifters=goal.lifters,
            cost=goal.cost,
            target_m=goal.target_m,
            done=done,
        )
    return protocol.GoalMessage(
        seq=seq,
        state_seq=state_seq,
        task="shape",
        jam=goal.jam,
        desired_m=[tuple(p) for p in np.asarray(goal.desired_positions_m).tolist()],
        done=done,
    )

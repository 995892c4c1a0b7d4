"""Between the wire protocol and the tasks: state frames as states.

The coordinator and the PettingZoo env's bus backend both read state frames the way the
tasks read simulation states (``bcsr.agents.protocol.goal_message`` turns the tasks'
goals into messages).
"""

import numpy as np

from bcsr.agents import protocol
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

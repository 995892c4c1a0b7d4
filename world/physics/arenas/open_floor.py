"""The open floor of the tracking, scaling and failure tests (Figs 10, 11, 13)."""

import math

from bcsr.world.physics.arenas.base import Arena
from bcsr.world.physics.parameters import RobotParameters

TRAVEL_M = 1.5
"""From the starting circle's edge to the default target, for every size of robot."""


class OpenFloor(Arena):
    """Nothing but floor; the target lies along +x, ``travel_m`` beyond the robot."""

    name = "open"

    def __init__(self, travel_m: float = TRAVEL_M) -> None:
        if not travel_m > 0:
            raise ValueError("travel_m must be positive")
        self.travel_m = float(travel_m)
        self.default_target_m = (self.travel_m, 0.0)

    def target_for(self, robot: RobotParameters) -> tuple[float, float]:
        """``travel_m`` beyond the edge of the robot's starting circle.

        Measured from the edge, not the centre, so a larger robot travels as far as
        a small one (a 96-subunit circle's 2.75 m radius would swallow a target
        1.5 m from its centre).
        """
        return (robot.loop_length_m / (2.0 * math.pi) + self.travel_m, 0.0)

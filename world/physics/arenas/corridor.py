"""A corridor narrower than the robot, through a barrier it can't go around (Fig 12)."""

import pymunk

from bcsr.world.physics.arenas.base import Arena, add_wall

DEFAULT_WIDTH_M = 0.4
"""The paper's corridor: 40 cm, narrower than the robot's 69 cm circle (Fig 12)."""

WALL_THICKNESS_M = 0.02
BARRIER_HALF_SPAN_M = 2.0
"""The barrier reaches 2 m either side of the corridor: far beyond the robot's reach, so
the only way to the target is through the corridor."""


class Corridor(Arena):
    """A straight corridor along +x; the robot starts before it, the target is past it.

    The entrance is 0.7 m from the start, clear of the robot's 0.39 m outer radius, and
    the target 0.5 m past the exit, so the stop condition means the robot came through.
    """

    name = "corridor"
    SCENARIO_OPTIONS = {"corridor_width_m": "width_m"}

    def __init__(self, width_m: float = DEFAULT_WIDTH_M, length_m: float = 1.0) -> None:
        if not width_m > 0 or not length_m > 0:
            raise ValueError("corridor width and length must be positive")
        self.width_m = float(width_m)
        self.length_m = float(length_m)
        self.entrance_x_m = 0.7
        self.exit_x_m = self.entrance_x_m + self.length_m
        self.default_target_m = (self.exit_x_m + 0.5, 0.0)

    def walls(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """The corridor's side walls and, at both its ends, the barrier out to ±2 m."""
        x0, x1, half = self.entrance_x_m, self.exit_x_m, self.width_m / 2.0
        far = BARRIER_HALF_SPAN_M
        segments = []
        for side in (-1.0, 1.0):
            segments.append(((x0, side * half), (x1, side * half)))
            segments.append(((x0, side * half), (x0, side * far)))
            segments.append(((x1, side * half), (x1, side * far)))
        return segments

    def build(self, space: pymunk.Space) -> None:
        """Add the corridor's and the barrier's walls as static scenery."""
        for start, end in self.walls():
            add_wall(space, start, end, WALL_THICKNESS_M)

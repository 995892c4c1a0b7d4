"""What every arena provides to the physics core."""

import pymunk

from bcsr.world.physics.parameters import RobotParameters
from bcsr.world.physics.robot import SCENERY_FILTER


class Arena:
    """An empty floor; subclasses add scenery and instruments.

    The robot starts with its subunits' centroid at ``start_m`` and, unless the task
    says otherwise, tracks ``default_target_m``.
    """

    name = "open"
    SCENARIO_OPTIONS: dict[str, str] = {}
    """Scenario options this arena takes, each with its keyword here: the arena owns
    them (``ScenarioOptions`` only carries them)."""
    start_m: tuple[float, float] = (0.0, 0.0)
    default_target_m: tuple[float, float] = (1.5, 0.0)
    """Where the robot goes unless told otherwise (``target_for``)."""

    def target_for(self, robot: RobotParameters) -> tuple[float, float]:
        """The default target for this robot.

        ``default_target_m`` unless the arena places it by the robot's size.
        """
        return self.default_target_m

    def build(self, space: pymunk.Space) -> None:
        """Add the arena's bodies and shapes to ``space``."""

    def before_step(self, step_s: float) -> None:
        """Called before every physics step, for moving scenery."""

    def readouts(self, step_s: float) -> dict[str, float]:
        """Instrument readings after the last physics step."""
        return {}

    def walls(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """Static wall segments, for drawing."""
        return []

    def bodies_to_draw(self) -> list[pymunk.Body]:
        """Moving scenery bodies, for drawing."""
        return []


def add_wall(
    space: pymunk.Space,
    start_m: tuple[float, float],
    end_m: tuple[float, float],
    thickness_m: float,
) -> pymunk.Segment:
    """A static wall segment of the scenery."""
    wall = pymunk.Segment(space.static_body, start_m, end_m, thickness_m / 2.0)
    wall.friction = 1.0  # Chipmunk multiplies: robot against wall gets the robot's μ
    wall.filter = SCENERY_FILTER
    space.add(wall)
    return wall

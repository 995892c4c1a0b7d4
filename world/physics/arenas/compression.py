"""Two plates that squeeze the robot, for the compression test (Fig 7)."""

import pymunk

from bcsr.world.physics.arenas.base import Arena
from bcsr.world.physics.robot import SCENERY_FILTER

PLATE_LENGTH_M = 1.2
PLATE_THICKNESS_M = 0.02


class CompressionPlates(Arena):
    """Two plates parallel to y at x = ±gap/2 around the robot's start.

    ``plate_speed_mps`` (set by the experiment) closes them symmetrically; the readout
    is the force the robot pushes back on the plates with, averaged over both.
    """

    name = "plates"

    def __init__(self, initial_gap_m: float = 1.0) -> None:
        if not initial_gap_m > 0:
            raise ValueError("initial_gap_m must be positive")
        self.initial_gap_m = float(initial_gap_m)
        self.plate_speed_mps = 0.0
        self.plates: list[pymunk.Body] = []
        self.default_target_m = (0.0, 0.0)

    def build(self, space: pymunk.Space) -> None:
        """Add the two kinematic plates, parallel to y at x = ±initial_gap/2."""
        for side in (-1.0, 1.0):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            body.position = (side * self.initial_gap_m / 2.0, 0.0)
            half = PLATE_LENGTH_M / 2.0
            shape = pymunk.Segment(body, (0, -half), (0, half), PLATE_THICKNESS_M / 2.0)
            shape.friction = 1.0
            shape.filter = SCENERY_FILTER
            space.add(body, shape)
            self.plates.append(body)

    @property
    def gap_m(self) -> float:
        """Current distance between the plates' centre lines."""
        return self.plates[1].position.x - self.plates[0].position.x

    def before_step(self, step_s: float) -> None:
        """Close the plates symmetrically at ``plate_speed_mps``."""
        for side, plate in zip((1.0, -1.0), self.plates, strict=True):
            plate.velocity = (side * self.plate_speed_mps, 0.0)

    def readouts(self, step_s: float) -> dict[str, float]:
        """Mean normal force on the two plates over the last physics step, newtons."""
        total = 0.0
        for plate in self.plates:
            total += _normal_impulse(plate)
        return {"plate_force_n": total / 2.0 / step_s, "plate_gap_m": self.gap_m}

    def bodies_to_draw(self) -> list[pymunk.Body]:
        """The two plates."""
        return list(self.plates)


def _normal_impulse(body: pymunk.Body) -> float:
    """Sum of |x impulse| over the body's contacts in the last physics step."""
    impulses: list[float] = []
    body.each_arbiter(lambda arbiter: impulses.append(abs(arbiter.total_impulse.x)))
    return sum(impulses)

"""An object tethered to a load cell, for the grasp-and-pull test (Fig 8)."""

import math

import pymunk

from bcsr.world.physics.arenas.base import Arena
from bcsr.world.physics.parameters import STANDARD_GRAVITY_MPS2
from bcsr.world.physics.robot import SCENERY_FILTER

OBJECT_MASS_KG = 0.5
"""Both test objects weigh 0.5 kg (§V-B)."""

OBJECT_SIZE_M = 0.05
"""The cube is 5 cm wide and the cylinder 5 cm in diameter (§V-B)."""

OBJECT_FLOOR_FRICTION = 0.3
"""Paper-covered object on the paper-covered stage (§V-B): μ of paper on paper."""

LOAD_CELL_STIFFNESS_N_PER_M = 500.0
"""The force sensor's tether: stiff, so 17 N (the paper's best pull) stretches it
3.4 cm, less than the object's own size."""

LOAD_CELL_DAMPING_NS_PER_M = 5.0
"""Damping of the tether, so the reading does not ring."""

TETHER_LENGTH_M = 0.3


def _tether_force_n(tether: pymunk.DampedSpring, distance_m: float) -> float:
    """Chipmunk's spring force (positive pushes apart): the tension, negated.

    Tension k·stretch + c·stretch rate while taut, zero while slack: pull only.
    """
    stretch = distance_m - tether.rest_length
    if stretch <= 0.0 or distance_m <= 0.0:
        return 0.0
    held = tether.b
    anchor = tether.a.local_to_world(tether.anchor_a)
    offset = held.local_to_world(tether.anchor_b) - anchor
    rate = held.velocity_at_local_point(tether.anchor_b).dot(offset) / distance_m
    tension = LOAD_CELL_STIFFNESS_N_PER_M * stretch + LOAD_CELL_DAMPING_NS_PER_M * rate
    return -max(0.0, tension)


class LoadCell(Arena):
    """A cube or cylinder 0.8 m ahead of the robot, tethered to an anchor beyond it.

    The robot engulfs the object from the −x side and pulls it back toward −x; the
    tether's tension is the load cell's reading, ``load_cell_force_n``.
    """

    def __init__(self, object_shape: str = "cube") -> None:
        if object_shape not in ("cube", "cylinder"):
            raise ValueError(
                f"object_shape must be cube or cylinder, not {object_shape!r}"
            )
        self.name = object_shape
        self.object_shape = object_shape
        self.object_position_m = (0.8, 0.0)
        self.anchor_m = (self.object_position_m[0] + TETHER_LENGTH_M, 0.0)
        self.default_target_m = self.object_position_m
        self.object: pymunk.Body | None = None
        self._tether: pymunk.DampedSpring | None = None

    def build(self, space: pymunk.Space) -> None:
        """Add the object, its floor friction and its tether to the anchor."""
        body = pymunk.Body()
        body.position = self.object_position_m
        shape: pymunk.Shape
        if self.object_shape == "cube":
            shape = pymunk.Poly.create_box(body, (OBJECT_SIZE_M, OBJECT_SIZE_M))
        else:
            shape = pymunk.Circle(body, OBJECT_SIZE_M / 2.0)
        shape.mass = OBJECT_MASS_KG
        shape.friction = 1.0
        shape.filter = SCENERY_FILTER
        space.add(body, shape)
        floor = pymunk.PivotJoint(space.static_body, body, (0, 0), (0, 0))
        floor.max_bias = 0.0
        floor.max_force = OBJECT_FLOOR_FRICTION * OBJECT_MASS_KG * STANDARD_GRAVITY_MPS2
        spin = pymunk.GearJoint(space.static_body, body, 0.0, 1.0)
        spin.max_bias = 0.0
        spin.max_force = floor.max_force * OBJECT_SIZE_M / 3.0
        # A tether is a string: it pulls when stretched and never pushes. Chipmunk's
        # own damping acts both ways, so the damping is in the tension instead, and
        # the tension is clipped at zero (slack).
        tether = pymunk.DampedSpring(
            space.static_body,
            body,
            self.anchor_m,
            (0, 0),
            TETHER_LENGTH_M,
            LOAD_CELL_STIFFNESS_N_PER_M,
            0.0,
        )
        tether.force_func = _tether_force_n
        space.add(floor, spin, tether)
        self.object = body
        self._tether = tether

    def readouts(self, step_s: float) -> dict[str, float]:
        """The tether's tension in newtons (a slack tether reads zero)."""
        assert self.object is not None
        dx = self.anchor_m[0] - self.object.position.x
        dy = self.anchor_m[1] - self.object.position.y
        stretch = math.hypot(dx, dy) - TETHER_LENGTH_M
        return {"load_cell_force_n": max(0.0, LOAD_CELL_STIFFNESS_N_PER_M * stretch)}

    def bodies_to_draw(self) -> list[pymunk.Body]:
        """The tethered object, once built."""
        return [self.object] if self.object is not None else []

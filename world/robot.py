"""The robot in a pymunk space: subunits, membrane hinges, floor friction and jamming.

Top view, no gravity in the plane. Floor friction and wheg drive follow pymunk's
top-down tank example: each subunit has a kinematic "control body", and constraints
between the two act on velocity only (``max_bias = 0`` or zero stiffness), so Chipmunk
resolves friction and traction inside its solver, not Python.

- Driving (η = ±1): the wheg's geared DC motor has a DC motor's linear force-speed
  curve, from the stall force f_w = 1.6 N at rest to zero at the 4 cm/s no-load speed.
  That is a damper of f_w / v_max = 40 N·s/m along the heading toward η·4 cm/s: a
  DampedSpring of zero stiffness whose axis is the heading. Across the heading the wheg
  resists sideways slip with a second damper of the same rate, 1.6 N at 4 cm/s of slip.
  Chipmunk applies dampers implicitly, so they stay stable at any step; a Coulomb law
  sideways (a capped GrooveJoint) was tried and left the soft loop stuck in most
  trials, where the real robot moves (Fig 10), so the wheg's sideways grip is viscous.
- Vibrating (η = 0, a lifter): wheg stowed; a PivotJoint holds the subunit still up to
  f_k = 0.76 N in any direction and lets it slide at f_k beyond (Coulomb friction).
- Failed: the same with the higher friction of a subunit that does not vibrate.
- Spin: a GearJoint resists rotation with the friction force times a lever arm.

The membrane: each subunit carries the halves of the two links beside it (a subunit is
fixed to the membrane), and neighbouring links meet at a hinge (§IV: two rigid links
between two subunits, jointed). Each hinge has a RotaryLimitJoint at ±90° (§IV), a weak
DampedRotarySpring toward the natural loop shape, and a GearJoint "clutch" whose torque
limit is the jam level times the yield torque: jammed, each hinge holds its current
angle until the bending moment exceeds the yield torque.
"""

import math

import numpy as np
import pymunk
import pymunk.batch
from numpy.typing import NDArray

from world.layout import LoopLayout
from world.parameters import RobotParameters

SUBUNIT_CATEGORY = 0b001
MEMBRANE_CATEGORY = 0b010
SCENERY_CATEGORY = 0b100
"""Collision categories. The membrane touches itself and the scenery: the loop cannot
fold through itself, and two subunits' membrane pieces meeting is what limits bending
in the paper's model (§IV). Neighbours are hinged and never collide. The subunit's own
body, inside the membrane's width, touches only scenery."""

SUBUNIT_FILTER = pymunk.ShapeFilter(categories=SUBUNIT_CATEGORY, mask=SCENERY_CATEGORY)
MEMBRANE_FILTER = pymunk.ShapeFilter(
    categories=MEMBRANE_CATEGORY, mask=MEMBRANE_CATEGORY | SCENERY_CATEGORY
)
SCENERY_FILTER = pymunk.ShapeFilter(categories=SCENERY_CATEGORY)

CONTACT_FRICTION = 0.5
"""Coulomb coefficient between the robot and scenery (walls, objects, plates): polymer on
paper-covered surfaces, as on the paper's test stage (§II-C, §V-B)."""

DRIVING, VIBRATING, FAILED = 0, 1, 2
"""A subunit's floor contact, from its η and whether it failed."""

_AXIS_LENGTH_M = 1.0
"""Distance of the dampers' anchors from the subunit: only their direction matters, and
1 m is far beyond a control period's travel (4 mm), so the axes stay true to within
0.004 rad between the updates at each control tick."""


class _SubunitFloor:
    """The constraints between one subunit and the floor, switched by its mode."""

    def __init__(self, space: pymunk.Space, body: pymunk.Body, p: RobotParameters):
        self.space = space
        self.parameters = p
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = body.position
        control.angle = body.angle
        space.add(control)
        self.control = control
        damping = p.wheg_traction_n / p.wheg_speed_mps
        # Driving: the motor's damper along the heading, the grip's across it.
        self.motor = pymunk.DampedSpring(
            body, control, (_AXIS_LENGTH_M, 0), (0, 0), _AXIS_LENGTH_M, 0.0, damping
        )
        self.grip = pymunk.DampedSpring(
            body, control, (0, _AXIS_LENGTH_M), (0, 0), _AXIS_LENGTH_M, 0.0,
            p.wheg_lateral_grip_n / p.wheg_speed_mps,
        )
        # Sliding (vibrating or failed): Coulomb friction.
        self.slide = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
        self.slide.max_bias = 0.0  # velocity only, never position: this is friction
        self.spin = pymunk.GearJoint(control, body, 0.0, 1.0)
        self.spin.max_bias = 0.0
        space.add(self.spin, self.slide)
        self.mode = VIBRATING
        self._set_friction(p.vibrating_friction_n)

    def _set_friction(self, force_n: float) -> None:
        self.slide.max_force = force_n
        self.spin.max_force = force_n * self.parameters.friction_torque_arm_m

    def set_mode(self, mode: int) -> None:
        """Switch between driving, vibrating and failed contact with the floor."""
        p = self.parameters
        if mode == DRIVING and self.mode != DRIVING:
            self.space.remove(self.slide)
            self.space.add(self.motor, self.grip)
        elif mode != DRIVING and self.mode == DRIVING:
            self.space.remove(self.motor, self.grip)
            self.space.add(self.slide)
        self._set_friction({
            DRIVING: p.wheg_lateral_grip_n,
            VIBRATING: p.vibrating_friction_n,
            FAILED: p.failed_friction_n,
        }[mode])
        self.mode = mode


class Robot:
    """The loop of subunits and membrane hinges, built into ``space`` at ``layout``."""

    def __init__(
        self, space: pymunk.Space, parameters: RobotParameters, layout: LoopLayout
    ) -> None:
        self.parameters = p = parameters
        n = p.subunit_count
        half_side = p.subunit_spacing_m / 2.0
        self.subunits: list[pymunk.Body] = []
        self._floors: list[_SubunitFloor] = []
        for i in range(n):
            body = pymunk.Body()
            body.position = tuple(layout.subunit_positions_m[i])
            body.angle = float(layout.subunit_headings_rad[i])
            subunit = pymunk.Circle(body, p.subunit_radius_m)
            subunit.mass = p.subunit_mass_kg
            subunit.friction = CONTACT_FRICTION
            subunit.filter = SUBUNIT_FILTER
            # Local x is the heading, local y the membrane's direction around the loop.
            membrane = pymunk.Segment(
                body, (0, -half_side), (0, half_side), p.membrane_width_m / 2.0
            )
            membrane.mass = p.membrane_mass_per_subunit_kg
            membrane.friction = CONTACT_FRICTION
            membrane.filter = MEMBRANE_FILTER
            space.add(body, subunit, membrane)
            self.subunits.append(body)
            self._floors.append(_SubunitFloor(space, body, p))

        limit = p.hinge_bend_limit_rad
        rest = 2.0 * math.pi / n  # the membrane's natural shape is the circle
        self.clutches: list[pymunk.GearJoint] = []
        headings = np.asarray(layout.subunit_headings_rad, dtype=float)
        for i in range(n):
            before, after = self.subunits[i - 1], self.subunits[i]
            # after.angle − before.angle is hinge i's bending plus a whole turn where the
            # loop closes (body angles are continuous around the loop, not wrapped).
            whole_turns = headings[i] - headings[i - 1] - layout.turning_rad[i]
            hinge = pymunk.PivotJoint(before, after, (0, half_side), (0, -half_side))
            hinge.collide_bodies = False
            bend_limit = pymunk.RotaryLimitJoint(
                before, after, whole_turns - limit, whole_turns + limit
            )
            # Chipmunk's rotary spring measures a.angle − b.angle (its limit joint
            # measures b − a), hence the sign.
            spring = pymunk.DampedRotarySpring(
                before, after, -(whole_turns + rest), p.soft_bending_stiffness_nm_per_rad,
                p.soft_bending_damping_nms_per_rad,
            )
            clutch = pymunk.GearJoint(before, after, 0.0, 1.0)
            clutch.max_bias = 0.0  # hold the current angle: friction between grains
            space.add(hinge, bend_limit, spring)
            self.clutches.append(clutch)

        self._space = space
        self._modes = np.full(n, VIBRATING, dtype=np.int8)
        self._eta = np.zeros(n, dtype=np.int8)
        self._jam_level = 0.0
        self._clutches_in_space = False
        self._table = _BodyTable(space, self.subunits, [f.control for f in self._floors])

    def set_commands(self, eta: NDArray[np.integer], failed: NDArray[np.bool_]) -> None:
        """Apply each subunit's η (−1, 0, +1); failed subunits ignore theirs.

        Also moves every control body onto its subunit, turned to its heading and
        moving at its drive velocity, so each drive points along its subunit's heading.
        """
        modes = np.where(failed, FAILED, np.where(eta != 0, DRIVING, VIBRATING))
        for i in np.flatnonzero(modes != self._modes):
            self._floors[i].set_mode(int(modes[i]))
        self._modes = modes.astype(np.int8)
        self._eta = np.where(modes == DRIVING, eta, 0).astype(np.int8)
        self._table.follow(self.parameters.wheg_speed_mps * self._eta)

    def set_jam_level(self, level: float) -> None:
        """Set how rigid the membrane is, 0 (soft) to 1 (fully jammed).

        The clutches join the space only while the level is above zero: a soft
        membrane costs the solver nothing for them.
        """
        if level == self._jam_level:
            return
        if level > 0.0 and not self._clutches_in_space:
            self._space.add(*self.clutches)
            self._clutches_in_space = True
        elif level == 0.0 and self._clutches_in_space:
            self._space.remove(*self.clutches)
            self._clutches_in_space = False
        torque = level * self.parameters.jam_yield_torque_nm
        for clutch in self.clutches:
            clutch.max_force = torque
        self._jam_level = level

    def subunit_poses(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Positions (N, 2) in metres and headings (N,) in radians, wrapped to (−π, π]."""
        positions, angles = self._table.subunit_poses()
        return positions, np.arctan2(np.sin(angles), np.cos(angles))

    def hinge_positions(self) -> NDArray[np.float64]:
        """Where each hinge is, (N, 2): hinge i joins subunits i − 1 and i."""
        positions, angles = self._table.subunit_poses()
        half_side = self.parameters.subunit_spacing_m / 2.0
        # The hinge is half a side behind each subunit along the membrane (−local y).
        return positions + half_side * np.stack([np.sin(angles), -np.cos(angles)], axis=1)


class _BodyTable:
    """Batched reads and writes of the space's bodies (``pymunk.batch``).

    One body at a time costs microseconds of Python each; with a hundred subunits that
    would cost more than the physics. The batch calls move every body in one C call.
    """

    _POSE = pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.ANGLE
    _MOTION = _POSE | pymunk.batch.BodyFields.VELOCITY

    def __init__(
        self, space: pymunk.Space, subunits: list[pymunk.Body], controls: list[pymunk.Body]
    ) -> None:
        self._space = space
        buffer = pymunk.batch.Buffer()
        pymunk.batch.get_space_bodies(space, pymunk.batch.BodyFields.BODY_ID, buffer)
        ids = np.frombuffer(buffer.int_buf(), dtype=np.uintp)
        row = {int(body_id): index for index, body_id in enumerate(ids)}
        self._subunit_rows = np.array([row[b.id] for b in subunits], dtype=np.intp)
        self._control_rows = np.array([row[b.id] for b in controls], dtype=np.intp)
        self._body_count = len(ids)
        self._read = pymunk.batch.Buffer()
        self._write = pymunk.batch.Buffer()
        self._motion = np.zeros((self._body_count, 5))
        self._write.set_float_buf(self._motion.reshape(-1))

    def _get(self, fields: pymunk.batch.BodyFields, width: int) -> NDArray[np.float64]:
        self._read.clear()
        pymunk.batch.get_space_bodies(self._space, fields, self._read)
        table = np.frombuffer(self._read.float_buf(), dtype=np.float64)
        if table.size != self._body_count * width:
            raise RuntimeError("bodies were added to the space after the robot")
        return table.reshape(self._body_count, width)

    def subunit_poses(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        table = self._get(self._POSE, 3)[self._subunit_rows]
        return table[:, :2].copy(), table[:, 2].copy()

    def follow(self, drive_speed_mps: NDArray[np.float64]) -> None:
        """Put each control body on its subunit, at its heading, at its drive speed.

        The batch write sets every body in the space, so the others are written back as
        they were read.
        """
        self._motion[:] = self._get(self._MOTION, 5)
        subunits = self._motion[self._subunit_rows]
        heading = subunits[:, 2]
        controls = np.empty_like(subunits)
        controls[:, :3] = subunits[:, :3]
        controls[:, 3] = drive_speed_mps * np.cos(heading)
        controls[:, 4] = drive_speed_mps * np.sin(heading)
        self._motion[self._control_rows] = controls
        pymunk.batch.set_space_bodies(self._space, self._MOTION, self._write)

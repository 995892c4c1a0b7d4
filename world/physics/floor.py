"""The floor under the subunits: wheg drive, sliding friction, the soft membrane's drag.

All of it acts as a force and a torque on each robot body (subunits and membrane
links), set before every physics step. Each law is steep somewhere (the motor's curve,
40 N per m/s; friction at creep speeds, f / v_s, 150 N per m/s), far steeper than one
25 ms step of a 0.37 kg body can follow explicitly. So every law is applied
*velocity-implicitly*: the force is the law evaluated at the velocity the body will
have at the end of the step. That end
velocity is what the step brings without the floor (the body's velocity now plus the
load it felt over the last step: its change of velocity minus the floor force it was
given) plus the floor force's own share, solved in closed form for each law. In steady
motion under a steady load this is exact (the law balances the load), and it is stable
for any step: backward Euler, with the load from the last step.

The laws, in the subunit's frame (along its heading, across it):

- **Driving (η = ±1).** The wheg's geared DC motor: F = f_i s (η − s v_h / v_i) along
  the heading, the wheg slipping beyond ±f_i s; across, grip −(f_w / v_max) v_across.
  f_i, v_i are the unit's own motor (``motor_variation``), s the spoke ripple
  (``wheg_ripple``). Its spin is resisted by the rubber as Coulomb friction.
- **Vibrating (η = 0).** No stiction: the friction grows with the drift speed and
  tends to the kinetic f_k = 0.76 N (``regularised_friction_n``), in every direction
  and in spin.
- **Failed.** Its wheg stowed, its body slides at its unvibrated friction
  (``failed_friction_n``), regularised like a vibrating contact while the ring around
  it is shaken by any vibrating subunit, plain Coulomb otherwise.
- **Jammed load share.** A jammed ring is a rigid frame that stands on its driving
  whegs, which protrude below the bodies: while some wheg drives, a stowed subunit
  (vibrating or failed) keeps only ``stowed_load_share`` of its weight on the floor,
  and so of its friction, in proportion to the jam level.
- **Soft membrane.** While soft, the band sags onto the floor between the mounts
  and drags there with its own weight (``soft_membrane_floor_friction``); jamming
  lifts it, in proportion to the jam level.
  Each body carries the drag of the membrane it holds, a stowed subunit its mount's
  and a membrane link its own, in sliding and in spin (at the same mean lever arm as
  a subunit's contact), regularised like a vibrating contact while any subunit
  vibrates. A driving subunit's wheg holds its own mount up.
"""

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bcsr.world.physics.parameters import STANDARD_GRAVITY_MPS2, RobotParameters

DRIVING, VIBRATING, FAILED, MEMBRANE_LINK = 0, 1, 2, 3
"""A body's floor contact: a subunit's from its η and whether it failed; a membrane
link's is its drag alone."""

COULOMB_SLIP_SPEED_MPS = 1e-5
"""The slip speed that stands in for plain Coulomb friction (no vibration): a contact
under a load below its friction creeps at 10 µm/s times load / (friction − load),
a millimetre in a minute and a half at most loads; well below what a tracker sees."""

MOTOR_STREAM = 1
"""The seed's stream for the motors and whegs (``numpy.random.default_rng``)."""

# The laws' constants as 0-d arrays. numpy dispatches an operation on a Python number
# about 0.6 µs slower than one on an array (it first works out the number's dtype),
# which at a few dozen bodies is half the operation's cost. Same values, same loops,
# same results to the bit.
_HALF, _ONE, _TWO, _FOUR = (np.array(value) for value in (0.5, 1.0, 2.0, 4.0))
_MINUS_I = np.array(-1j)
_NO_DIVISION_BY_ZERO_MPS = np.array(1e-15)


def regularised_friction_n(
    kinetic_n: NDArray[np.float64] | float,
    speed_mps: NDArray[np.float64] | float,
    slip_speed_mps: NDArray[np.float64] | float,
) -> NDArray[np.float64]:
    """Sliding friction of a vibrating contact: f · v / (v + v_s).

    A contact that vibrates has no stiction: the vibration makes it slip to and fro
    faster than a slow drift, so the mean friction grows from zero in proportion to
    the drift, with slope f / v_s, and reaches the kinetic value f once the drift is
    well above the vibration's own slip speed v_s (friction under tangential dither:
    Popov et al. 2010 give (2/π) f arcsin(v / v_d) below the dither speed v_d). This
    rational form has that slope and limit, and a closed-form implicit step
    (``end_slide_speed``).
    """
    speed = np.asarray(speed_mps, dtype=float)
    return np.asarray(kinetic_n) * speed / (speed + slip_speed_mps)


def end_slide_speed(
    free_speed_mps: NDArray[np.float64],
    friction_step_mps: NDArray[np.float64],
    slip_speed_mps: NDArray[np.float64] | float,
) -> NDArray[np.float64]:
    """The speed w ≥ 0 at the end of a step that friction f v / (v + v_s) slows.

    w = u − a w / (w + v_s), with u the speed without friction and a = f dt / m the
    most the friction can take off in one step: the positive root of
    w² + (v_s − u + a) w − u v_s = 0.
    """
    b = slip_speed_mps - free_speed_mps
    b += friction_step_mps
    # In place: on a few dozen bodies an allocation costs about what the sum does.
    root = b * b
    root += _FOUR * free_speed_mps * slip_speed_mps
    np.sqrt(root, out=root)
    root -= b
    root *= _HALF
    return root


def wheg_ripple(
    rolled_m: NDArray[np.float64], p: RobotParameters
) -> NDArray[np.float64]:
    """The thrust of a spoked wheg relative to its mean, at a rolled distance.

    A wheg is a rimless wheel: it stands on one spoke at a time, from −π/k to π/k about
    the vertical for k spokes. Under a constant motor torque T the push on the floor
    is T / (r cos ψ), so it rises toward the end of each spoke's stance. Normalised by
    its mean over a stance (the paper's 1.6 N is a mean), it runs from 0.95 to 1.10 for
    six spokes, once per 1/k of the wheg's circumference.
    """
    pitch_m, stance_rad, mean_secant = _spoke(p.wheg_spokes, p.wheg_circumference_m)
    stance = np.mod(rolled_m / pitch_m, _ONE)
    spoke_angle = (stance - _HALF) * stance_rad
    return _ONE / (np.cos(spoke_angle) * mean_secant)


@functools.cache
def _spoke(
    spokes: float, circumference_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """A spoke's pitch, its stance's angle and the mean of sec ψ over the stance.

    As 0-d arrays (the module's constants say why). The stance runs over ψ in
    (−half, half); the mean is ln(tan(π/4 + half/2)) / half.
    """
    half = math.pi / spokes
    mean_secant = math.log(math.tan(math.pi / 4.0 + half / 2.0)) / half
    return (
        np.array(circumference_m / spokes),
        np.array(2.0 * half),
        np.array(mean_secant),
    )


@dataclass(frozen=True)
class _ModeTables:
    """Per-body quantities by floor contact, indexed by mode (``DRIVING``...)."""

    slide_n: NDArray[np.float64]  # sliding friction besides the membrane's drag
    spin_n: NDArray[np.float64]  # spin friction, as a force at the lever arm
    slip_mps: tuple[NDArray[np.float64], NDArray[np.float64]]  # unshaken, shaken
    stowed: NDArray[np.float64]  # 1 where the wheg is stowed (vibrating or failed)
    vibrating: NDArray[np.float64]  # 1 where it vibrates
    driving: NDArray[np.float64]  # 1 where the wheg drives
    undriven: NDArray[np.float64]  # 1 − driving: where the membrane drags


def _mode_tables(p: RobotParameters) -> _ModeTables:
    """The tables for ``p``: ``FloorForces.set_modes`` looks its bodies up in them."""

    def slip(failed_slip: float) -> NDArray[np.float64]:
        return np.array(
            [
                COULOMB_SLIP_SPEED_MPS,
                p.vibration_slip_speed_mps,
                failed_slip,
                failed_slip,
            ]
        )

    driving = np.array([1.0, 0.0, 0.0, 0.0])
    return _ModeTables(
        slide_n=np.array([0.0, p.vibrating_friction_n, p.failed_friction_n, 0.0]),
        spin_n=np.array(
            [p.wheg_traction_n, p.vibrating_friction_n, p.failed_friction_n, 0.0]
        ),
        # The vibration reaches failed subunits through the membrane only while some
        # subunit vibrates.
        slip_mps=(slip(COULOMB_SLIP_SPEED_MPS), slip(p.vibration_slip_speed_mps)),
        stowed=np.array([0.0, 1.0, 1.0, 0.0]),
        vibrating=np.array([0.0, 1.0, 0.0, 0.0]),
        driving=driving,
        undriven=1.0 - driving,
    )


class FloorForces:
    """Every robot body's floor force and torque, one physics step at a time.

    The bodies are the subunits, then ``link_count`` membrane links. ``seed`` draws
    each unit's motor (stall force and no-load speed within ``motor_variation``) and
    each wheg's starting spoke; ``None`` gives nominal motors with every wheg at the
    start of a stance.
    """

    def __init__(
        self,
        p: RobotParameters,
        mass_kg: NDArray[np.float64],
        moment_kgm2: NDArray[np.float64],
        seed: int | None,
        link_count: int = 0,
    ) -> None:
        self.parameters = p
        n = len(mass_kg) - link_count
        self._link_count = link_count
        self._mass_kg = np.asarray(mass_kg, dtype=float)
        self._moment_kgm2 = np.asarray(moment_kgm2, dtype=float)
        if seed is None:
            spread = np.zeros((2, n))
            rolled = np.zeros(n)
        else:
            # Its own stream of the seed: the initial rotation draws from the seed too.
            rng = np.random.default_rng([int(seed), MOTOR_STREAM])
            spread = rng.uniform(-p.motor_variation, p.motor_variation, size=(2, n))
            rolled = rng.uniform(0.0, p.wheg_circumference_m, size=n)
        # Each subunit's wheg; links have none (the drive acts on the first n bodies).
        self.rolled_m = rolled
        self.stall_n = p.wheg_traction_n * (1.0 + spread[0])
        self.speed_mps = p.wheg_speed_mps * (1.0 + spread[1])
        self._grip_slope = p.wheg_lateral_grip_n / p.wheg_speed_mps
        # Each body's share of its span's membrane: a subunit's mount, or one link.
        share = np.concatenate(
            [
                np.full(n, p.subunit_mount_share),
                np.full(link_count, p.membrane_link_length_m / p.subunit_spacing_m),
            ]
        )
        weight_n = share * p.membrane_mass_per_subunit_kg * STANDARD_GRAVITY_MPS2
        self._membrane_drag_n = p.soft_membrane_floor_friction * weight_n
        self._link_mask = np.concatenate([np.zeros(n), np.ones(link_count)])
        # Each body's velocity at the end of the last step as the floor alone would
        # have left it; the difference from its actual velocity is the load it felt.
        self._unloaded_velocity: NDArray[np.complex128] | None = None
        self._modes_version = 0
        self._prepared: tuple[float, float, int] | None = None
        self._unloaded_spin = np.zeros(n + link_count)
        self._tables = _mode_tables(p)
        self._all_modes = np.full(n + link_count, MEMBRANE_LINK, dtype=np.int8)
        self._level_n = np.empty((2, n + link_count))
        self._speeds = np.empty((2, n + link_count))
        # 0-d, as the module's constants.
        self._arm_m = np.array(p.friction_torque_arm_m)
        self.set_modes(np.full(n, VIBRATING, dtype=np.int8), np.zeros(n, np.int8))

    def set_modes(self, modes: NDArray[np.int8], eta: NDArray[np.integer]) -> None:
        """Each subunit's contact (DRIVING, VIBRATING, FAILED) and η, until changed.

        Called whenever a subunit changes role, at N = 96 nearly every tick: each
        quantity is looked up by mode from the tables built once (``_mode_tables``).
        """
        n = len(self.rolled_m)
        all_modes = self._all_modes  # the links' stay MEMBRANE_LINK
        all_modes[:n] = modes
        tables = self._tables
        self._driving_mask = tables.driving[all_modes]
        self._undriven_mask = tables.undriven[all_modes]
        self._any_driving = bool(np.count_nonzero(self._driving_mask))
        self._eta = np.zeros(n + self._link_count)
        self._eta[:n] = eta * self._driving_mask[:n].astype(bool)  # 0 where not
        # Failed subunits are shaken through the membrane while any subunit vibrates.
        shaken = bool(np.count_nonzero(tables.vibrating[all_modes]))
        self._slide_n = tables.slide_n[all_modes]
        self._spin_n = tables.spin_n[all_modes]
        self._stowed = tables.stowed[all_modes]
        self._slip_mps = np.empty((2, n + self._link_count))  # sliding, then spin
        self._slip_mps[:] = tables.slip_mps[int(shaken)][all_modes]
        self._modes_version += 1

    def _prepare(self, step_s: float, jam_level: float) -> None:
        """What depends only on the step, the modes and the jam level: once each.

        In three parts, each redone only when what it depends on changes: the step,
        the drive (the modes and the step) and the friction (all three; the jam level
        changes at every step while the membrane jams or vents).
        """
        key = (step_s, jam_level, self._modes_version)
        if key == self._prepared:
            return
        last_step_s, _, last_modes = self._prepared or (None, None, None)
        if step_s != last_step_s:
            self._prepare_step(step_s)
        if step_s != last_step_s or self._modes_version != last_modes:
            self._prepare_drive(step_s)
        self._prepare_friction(jam_level)
        self._prepared = key

    def _prepare_step(self, step_s: float) -> None:
        """Each body's change of velocity per newton over a step, and the like."""
        arm = self.parameters.friction_torque_arm_m
        self._per_mass = step_s / self._mass_kg
        # As complex numbers for the complex forces: numpy would convert it at every
        # step, at the cost of a multiplication (the same one, to the bit).
        self._per_mass_complex = self._per_mass.astype(np.complex128)
        self._spin_gain = step_s / self._moment_kgm2
        # The sliding and spin rows' gains (``_level_step``).
        self._row_gain = np.stack([self._per_mass, arm * arm * self._spin_gain])
        n = len(self.rolled_m)
        self._wheg_per_mass = self._per_mass[:n]
        self._grip_denominator = 1.0 + self._grip_slope * self._wheg_per_mass

    def _prepare_drive(self, step_s: float) -> None:
        """The drive's share, on the subunits' rows only (the first n)."""
        n = len(self.rolled_m)
        driving = self._driving_mask[:n]
        self._wheg_eta = self._eta[:n]
        # Across the heading the grip is linear, its implicit step a gain: times i,
        # since it is the local force's imaginary part, and negated, since the wheg
        # is given the negated free velocity (``forces``).
        across_gain = (-self._grip_slope * driving) / self._grip_denominator
        self._across_gain_i = 1j * -across_gain
        self._roll_step = driving * step_s
        self._stall_drive_n = self.stall_n * driving
        self._slope_per_ripple2 = self._stall_drive_n / self.speed_mps

    def _prepare_friction(self, jam_level: float) -> None:
        """Each body's sliding and spin friction, with the membrane's drag."""
        p = self.parameters
        # A driving wheg holds its own mount up: no drag there.
        drag_n = (1.0 - jam_level) * self._membrane_drag_n * self._undriven_mask
        # While jammed and standing on driving whegs, stowed subunits weigh less.
        lifted = jam_level * (1.0 - p.stowed_load_share) if self._any_driving else 0.0
        carried = 1.0 - lifted * self._stowed
        # Sliding friction with the drag (one law along the velocity), and spin
        # friction as a force at the contact's mean lever arm: rows of one array, so
        # that one set of numpy calls solves both.
        level = self._level_n
        np.multiply(self._slide_n, carried, out=level[0])
        level[0] += drag_n
        np.multiply(self._spin_n, carried, out=level[1])
        level[1] += self._link_mask * drag_n
        self._level_step = level * self._row_gain

    def forces(
        self,
        heading_rad: NDArray[np.float64],
        velocity: NDArray[np.complex128],
        spin_rad_s: NDArray[np.float64],
        step_s: float,
        jam_level: float,
    ) -> tuple[NDArray[np.complex128], NDArray[np.float64]]:
        """The floor's force (x + iy, newtons) and torque (N·m) on every body.

        Runs before every physics step, so it is written for few numpy calls: at a
        dozen subunits each call's overhead, not the arithmetic, is the cost.
        """
        self._prepare(step_s, jam_level)
        if self._unloaded_velocity is None:  # the first step: no load felt yet
            self._unloaded_velocity, self._unloaded_spin = velocity, spin_rad_s
        # Where the step would bring each body without the floor: now plus the last
        # step's load, the change of velocity that the floor's force does not explain.
        # Kept negated, the direction friction pushes in: u − 2v is −(2v − u) to the
        # bit, and saves negating each law's result.
        against = self._unloaded_velocity - _TWO * velocity
        against_spin = self._unloaded_spin - _TWO * spin_rad_s

        # Sliding friction (with the drag) and spin friction, implicit, together.
        speeds = self._speeds
        np.abs(against, out=speeds[0])
        np.abs(against_spin, out=speeds[1])
        speeds[1] *= self._arm_m  # the contact's speed at its lever arm
        end = end_slide_speed(speeds, self._level_step, self._slip_mps)
        friction = regularised_friction_n(self._level_n, end, self._slip_mps)
        force = against * (friction[0] / (speeds[0] + _NO_DIVISION_BY_ZERO_MPS))
        torque = np.copysign(friction[1] * self._arm_m, against_spin)

        if self._any_driving:
            n = len(self.rolled_m)
            force[:n] += self._wheg_forces(heading_rad[:n], velocity[:n], against[:n])

        self._unloaded_velocity = velocity + force * self._per_mass_complex
        self._unloaded_spin = spin_rad_s + torque * self._spin_gain
        return force, torque

    def _wheg_forces(
        self,
        heading_rad: NDArray[np.float64],
        velocity: NDArray[np.complex128],
        against: NDArray[np.complex128],
    ) -> NDArray[np.complex128]:
        """The subunits' wheg forces, in the world frame (zero where not driving).

        ``against`` is each subunit's free velocity, negated (``forces``).
        """
        turn_back = np.exp(heading_rad * _MINUS_I)  # the heading's conjugate
        local_against = against * turn_back
        ripple = wheg_ripple(self.rolled_m, self.parameters)
        stall = self._stall_drive_n * ripple  # zero where not driving
        slope = self._slope_per_ripple2 * (ripple * ripple)
        # Along: F = stall η − slope v_end, v_end = u + F dt / m, within ±stall.
        along = (stall * self._wheg_eta + slope * local_against.real) / (
            _ONE + slope * self._wheg_per_mass
        )
        np.minimum(along, stall, out=along)
        np.maximum(along, -stall, out=along)
        # A driving wheg rolls with its hub; a stowed one keeps its spoke.
        self.rolled_m += (velocity * turn_back).real * self._roll_step
        return (along + self._across_gain_i * local_against.imag) / turn_back

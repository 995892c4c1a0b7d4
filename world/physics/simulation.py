"""The physics core: one pymunk space holding the robot and an arena.

It knows nothing of tasks or controllers. Each control period it takes every subunit's
η and pump switch, advances the physics, and reports the state a tracker would see.
Same parameters, arena and initial layout give the same trajectory, step for step.
"""

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace

import numpy as np
import pymunk
from numpy.typing import ArrayLike, NDArray

from bcsr.agents import protocol
from bcsr.world.physics import layout as loop_layout
from bcsr.world.physics.arenas import Arena, make_arena
from bcsr.world.physics.jamming import next_jam_level
from bcsr.world.physics.parameters import (
    RobotParameters,
    SimulationParameters,
)
from bcsr.world.physics.robot import Robot
from bcsr.world.physics.tracker import Tracker

STARTS = ("circle", "line")
"""Initial configurations of the loop."""


@dataclass(frozen=True)
class WorldState:
    """What the overhead tracker sees, plus the world's own bookkeeping."""

    time_s: float
    positions_m: NDArray[np.float64]  # (N, 2)
    headings_rad: NDArray[np.float64]  # (N,)
    failed: NDArray[np.bool_]  # (N,)
    jam_level: float
    readouts: dict[str, float] = field(default_factory=dict)


SEED_MAX = protocol.SEED_MAX
"""Seeds are 0 to 2⁶²: numpy's generators take no negative seed, and the wire
protocol's reset carries no larger one."""


def initial_rotation_rad(seed: int | None) -> float:
    """The robot's initial rotation for a seed: what varies between the trials.

    Seed ``None`` is the unrotated loop (subunit 0 heading along +x).
    """
    if seed is None:
        return 0.0
    return float(np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi))


class Simulation:
    """The robot in its arena, advanced one control period at a time.

    The simulated plant of the world's tick loop (``bcsr.world.runtime.plant.Plant``).
    """

    def __init__(
        self,
        robot: RobotParameters | None = None,
        simulation: SimulationParameters | None = None,
        arena: Arena | str = "open",
        start: str = "circle",
        rotation_rad: float = 0.0,
        failed: Iterable[int] = (),
        jam_level: float = 0.0,
        seed: int | None = None,
    ) -> None:
        self.robot_parameters = robot or RobotParameters()
        self.parameters = simulation or SimulationParameters()
        self.arena = make_arena(arena) if isinstance(arena, str) else arena
        n = self.robot_parameters.subunit_count
        if start == "circle":
            turning = loop_layout.circle_turning(self.robot_parameters)
        elif start == "line":
            turning = loop_layout.line_turning(self.robot_parameters)
        else:
            raise ValueError(f"unknown start {start!r}; expected one of {STARTS}")
        if not 0.0 <= jam_level <= 1.0:
            raise ValueError(f"jam_level must be within [0, 1], got {jam_level}")

        self.space = pymunk.Space()
        self.space.iterations = self.parameters.solver_iterations
        self.space.collision_slop = self.parameters.collision_slop_m
        self.space.collision_bias = (
            1.0 - self.parameters.overlap_correction_per_60th_s
        ) ** 60.0
        self.arena.build(self.space)
        self.layout = loop_layout.build_layout(
            self.robot_parameters, turning, self.arena.start_m, rotation_rad
        )
        self.robot = Robot(self.space, self.robot_parameters, self.layout, seed)
        self.tracker = Tracker(n, self.parameters, seed)
        self.failed = np.zeros(n, dtype=bool)
        self.fail(failed)
        self.ticks = 0
        self.time_s = 0.0
        self._arena_moves = type(self.arena).before_step is not Arena.before_step
        self.jam_level = float(jam_level)
        self.robot.set_jam_level(self.jam_level)
        self.robot.update_packing(self.robot.subunit_poses()[1])
        self.robot.set_commands(np.zeros(n, dtype=np.int8), self.failed)
        self._readouts: dict[str, float] = self.arena.readouts(
            self.parameters.physics_step_s
        )

    @property
    def subunit_count(self) -> int:
        """N."""
        return self.robot_parameters.subunit_count

    @property
    def control_period_s(self) -> float:
        """How long one ``step`` lasts."""
        return self.parameters.control_period_s

    def poses(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Every subunit's position (N, 2) and heading (N,) as the tracker sees them.

        What the world publishes (``Plant``), as the hardware bridge publishes its
        tracker's. Cheaper than ``state()``: the tick loop reads them between every
        two ticks, on the path every agent waits on.
        """
        return self.tracker.seen(*self.robot.subunit_poses())

    def recorded_poses(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The true poses: a recording of the model keeps its physics (``Plant``)."""
        return self.robot.subunit_poses()

    def tracked(self, state: WorldState) -> WorldState:
        """``state`` (this tick's) with the poses the tracker sees.

        What the subunits and the coordinator decide from; ``state()`` stays true.
        """
        positions_m, headings_rad = self.tracker.seen(
            state.positions_m, state.headings_rad
        )
        return replace(state, positions_m=positions_m, headings_rad=headings_rad)

    def recording_header(self) -> dict[str, object]:
        """What a recording needs to draw this simulation's runs."""
        return {
            "spacing_m": self.robot_parameters.subunit_spacing_m,
            "control_period_s": self.parameters.control_period_s,
            "walls": [list(map(list, wall)) for wall in self.arena.walls()],
        }

    jam_estimated = False
    """The model's jam level is its own, not an estimate (``Plant``)."""

    def pose_ages_s(self) -> None:
        """The model's poses are exact and current (``Plant``)."""
        return None

    def command_arrived(
        self, subunit_id: int, eta: int, pump_on: bool, safe_stop: bool
    ) -> None:
        """The model acts on commands only at its next ``step`` (``Plant``)."""

    def take_events(self) -> list[tuple[str, int | None, str]]:
        """The model finds no failures of its own (``Plant``)."""
        return []

    def fail(self, subunit_ids: Iterable[int]) -> None:
        """Mark subunits failed from now on: no drive, no vibration, pump off."""
        for subunit_id in subunit_ids:
            if not 0 <= int(subunit_id) < self.subunit_count:
                raise ValueError(
                    f"subunit id {subunit_id} out of range 0..{self.subunit_count - 1}"
                )
            self.failed[int(subunit_id)] = True

    def restore(self, subunit_ids: Iterable[int]) -> None:
        """Bring failed subunits back (their agent rejoined)."""
        for subunit_id in subunit_ids:
            self.failed[int(subunit_id)] = False

    def state(self) -> WorldState:
        """The current state; arrays are fresh copies."""
        positions, headings = self.robot.subunit_poses()
        return WorldState(
            time_s=self.time_s,
            positions_m=positions,
            headings_rad=headings,
            failed=self.failed.copy(),
            jam_level=self.jam_level,
            readouts=dict(self._readouts),
        )

    def step(
        self, eta: ArrayLike, pumps_on: ArrayLike, stopped: ArrayLike | None = None
    ) -> WorldState:
        """Apply every subunit's η and pump for one control period, then advance.

        ``eta`` holds −1, 0 or +1 per subunit; failed subunits' commands are ignored.
        ``stopped`` marks subunits told to stop safely (no drive, no vibration), as a
        failed one, for this period only.
        """
        eta = np.asarray(eta)
        pumps = np.asarray(pumps_on, dtype=bool)
        n = self.subunit_count
        if eta.shape != (n,) or pumps.shape != (n,):
            raise ValueError(f"need one η and one pump switch per subunit ({n})")
        eta_int = eta if eta.dtype == np.int8 else eta.astype(np.int8)
        if not (
            (eta_int is eta or np.array_equal(eta_int, eta))
            and -1 <= eta_int.min() <= eta_int.max() <= 1
        ):
            raise ValueError("η must be −1, 0 or +1")
        inert = (
            self.failed if stopped is None else self.failed | np.asarray(stopped, bool)
        )
        self.robot.set_commands(eta_int, inert)
        pumps_running = int(np.count_nonzero(pumps & ~self.failed))
        step_s = self.parameters.physics_step_s
        rp = self.robot_parameters
        jam_changes = pumps_running > 0 or self.jam_level > 0.0
        for _ in range(self.parameters.physics_substeps):
            if jam_changes:
                self.jam_level = next_jam_level(
                    self.jam_level,
                    pumps_running,
                    n,
                    step_s,
                    rp.jam_transition_s,
                    rp.unjam_transition_s,
                )
                self.robot.set_jam_level(self.jam_level)
            self.robot.drive(step_s)
            if self._arena_moves:
                self.arena.before_step(step_s)
            self.space.step(step_s)
        self.ticks += 1
        self.tracker.next_frame()
        # Counted in ticks, so the clock does not drift by rounding over long runs.
        self.time_s = self.ticks * self.parameters.control_period_s
        self._readouts = self.arena.readouts(step_s)
        state = self.state()
        self.robot.update_packing(state.headings_rad)  # for the next period
        return state

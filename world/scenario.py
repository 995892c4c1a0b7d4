"""A scenario: robot, arena, start and task from one set of checked options.

``ScenarioOptions`` is the one vocabulary of a run. ``bcsr sim``, ``bcsr world``,
``bcsr coordinator`` and ``bcsr launch`` take its fields as flags
(``bcsr.world.scenario_arguments``), the PettingZoo env as keywords of the same names,
and a reset on the bus as keys of the same names. The same options mean the same run
everywhere.
"""

import dataclasses
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from bcsr.agents import paper, protocol
from bcsr.agents.tracking import TRACKING_COSTS, TrackingCost
from bcsr.world.coordinator import algorithm1
from bcsr.world.coordinator.shapes import SHAPE_NAMES, ShapeName
from bcsr.world.coordinator.tasks import ShapeTask, Task, TrackingTask
from bcsr.world.physics.arenas import ARENAS, Arena, make_arena, scenario_options_of
from bcsr.world.physics.arenas.corridor import DEFAULT_WIDTH_M
from bcsr.world.physics.parameters import (
    RobotParameters,
    SimulationParameters,
)
from bcsr.world.physics.simulation import (
    SEED_MAX,
    STARTS,
    Simulation,
    initial_rotation_rad,
)
from bcsr.world.runtime.plant import MAX_TIME_S

JamMode = Literal["never", "auto", "always"]
JAM_MODES: tuple[JamMode, ...] = ("never", "auto", "always")
"""``never``; ``auto``: Algorithm 1's rule (jam once NA ≥ NA_desired scaled to N, then
stay jammed); ``always``: the coordinator holds every pump on from its first goal."""

MAX_SUBUNITS = protocol.MAX_SUBUNITS
"""The most subunits a scenario may have: the wire protocol's limit (1024), past which
every state frame is too long for an agent to take, so every agent would drop every
frame. The physics itself closes the loop much further (its layout to 1e-9 m up to
about 17 000 subunits in a circle), so this is the binding limit, and the one limit
everywhere: ``ScenarioOptions`` checks it before anything is built."""

ARENA_BOUND_M = 1000.0
"""How far from the origin, on either axis, a scenario's target (``--target``) may
lie, and the widest corridor (``--corridor-width``): 1 km. The largest robot (1024
subunits) starts in a circle of 30 m, and at its whegs' 4 cm/s a kilometre is 7 hours'
drive; past some bound the distances overflow (a target at 1.7e308 m made the
summary's distance infinite, which is not JSON)."""

TUNABLE_ROBOT_PARAMETERS = tuple(
    f.name for f in dataclasses.fields(RobotParameters) if f.name != "subunit_count"
)
"""The robot parameters a scenario may set (the count is ``subunits``)."""

TUNABLE_SIMULATION_PARAMETERS = tuple(
    f.name
    for f in dataclasses.fields(SimulationParameters)
    if f.name != "control_period_s"
)
"""The simulation parameters a scenario may set: how the physics is integrated. The
control period is not one: the coordinator and the agents keep time by it too, and
they read ``ScenarioOptions.simulation``."""


@dataclass(frozen=True)
class ScenarioOptions:
    """Everything that defines a run. Defaults: the paper's 12-subunit tracking test."""

    subunits: int = paper.SUBUNIT_COUNT_PROTOTYPE
    target_m: tuple[float, float] | None = None
    """None: the arena's default target (1.5 m beyond the starting circle on the open
    floor); for shapes, the shape's centre (None: where the robot starts)."""
    align: bool = False
    jam: JamMode = "never"
    start_jammed: bool = False
    """Start fully jammed, and stay jammed (the failure test's jammed circle)."""
    rock: bool | None = None
    """Lifters rock at 0.2 Hz; None: on in a corridor, off elsewhere."""
    arena: str = "open"
    corridor_width_m: float = DEFAULT_WIDTH_M
    shape: ShapeName | None = None
    failed: tuple[int, ...] = ()
    seed: int | None = 0
    rotation_deg: float | None = None
    """The robot's initial rotation in degrees (subunit 0 heads along it, the others
    follow counter-clockwise); None: drawn from the seed (``initial_rotation_rad``)."""
    start: str = "circle"
    cost: TrackingCost = "linearised"
    na_desired: float = paper.NORMALISED_ALIGNMENT_DESIRED_SIMULATION
    max_time_s: float = 300.0
    robot_params: Mapping[str, float] = field(default_factory=dict)
    """Robot parameters that differ from ``RobotParameters``' defaults, by name."""
    simulation_params: Mapping[str, float] = field(default_factory=dict)
    """Simulation parameters that differ from ``simulation``'s, by name
    (``TUNABLE_SIMULATION_PARAMETERS``), for a study of the numerics such as a solver
    setting halved; ``integration`` is ``simulation`` with them applied."""
    simulation: SimulationParameters = field(default_factory=SimulationParameters)

    def __post_init__(self) -> None:
        problems = []
        if self.subunits < 6:
            problems.append(f"subunits must be at least 6, got {self.subunits}")
        if self.subunits > MAX_SUBUNITS:
            problems.append(
                f"subunits must be at most {MAX_SUBUNITS}, the most the wire protocol "
                f"carries (agents/protocol.py MAX_SUBUNITS), got {self.subunits}"
            )
        if self.arena not in ARENAS:
            problems.append(
                f"arena must be one of {', '.join(ARENAS)}, got {self.arena!r}"
            )
        if self.jam not in JAM_MODES:
            problems.append(
                f"jam must be one of {', '.join(JAM_MODES)}, got {self.jam!r}"
            )
        if self.shape is not None and self.shape not in SHAPE_NAMES:
            problems.append(
                f"shape must be one of {', '.join(SHAPE_NAMES)}, got {self.shape!r}"
            )
        if self.start not in STARTS:
            problems.append(
                f"start must be one of {', '.join(STARTS)}, got {self.start!r}"
            )
        if self.start == "line" and self.subunits % 2:
            problems.append("a line start needs an even number of subunits")
        if self.cost not in TRACKING_COSTS:
            problems.append(f"cost must be one of {', '.join(TRACKING_COSTS)}")
        bad_ids = [i for i in self.failed if not 0 <= i < self.subunits]
        if bad_ids:
            problems.append(f"failed ids {bad_ids} are outside 0..{self.subunits - 1}")
        if self.seed is not None and not 0 <= self.seed <= SEED_MAX:
            problems.append(f"seed must be from 0 to {SEED_MAX}, got {self.seed}")
        if self.rotation_deg is not None and not (
            isinstance(self.rotation_deg, int | float)
            and not isinstance(self.rotation_deg, bool)
            and math.isfinite(self.rotation_deg)
        ):
            problems.append(
                "rotation must be a finite number of degrees, "
                f"got {self.rotation_deg!r}"
            )
        if self.target_m is not None and not all(
            math.isfinite(v) and abs(v) <= ARENA_BOUND_M for v in self.target_m
        ):
            problems.append(
                f"target must be within ±{ARENA_BOUND_M:g} m on each axis, got "
                f"{self.target_m}"
            )
        if not 0 < self.max_time_s <= MAX_TIME_S:
            problems.append(
                f"max time must be positive and at most {MAX_TIME_S:g} s (30 days), "
                f"got {self.max_time_s}"
            )
        if not 0 < self.corridor_width_m <= ARENA_BOUND_M:
            problems.append(
                f"corridor width must be positive and at most {ARENA_BOUND_M:g} m, "
                f"got {self.corridor_width_m}"
            )
        if not 0.0 < self.na_desired <= 1.0:
            problems.append(
                f"NA_desired (na_desired) must be within (0, 1], got {self.na_desired}"
            )
        unknown = sorted(
            set(self.simulation_params) - set(TUNABLE_SIMULATION_PARAMETERS)
        )
        if unknown:
            problems.append(
                f"unknown simulation parameter{'s' if len(unknown) > 1 else ''} "
                f"{', '.join(unknown)}; known: "
                f"{', '.join(TUNABLE_SIMULATION_PARAMETERS)}"
            )
        else:
            try:
                _ = self.integration  # builds it, checking every value
            except ValueError as error:
                problems.append(f"simulation parameters: {error}")
        unknown = sorted(set(self.robot_params) - set(TUNABLE_ROBOT_PARAMETERS))
        if unknown:
            problems.append(
                f"unknown robot parameter{'s' if len(unknown) > 1 else ''} "
                f"{', '.join(unknown)}; known: {', '.join(TUNABLE_ROBOT_PARAMETERS)}"
                + (" (the count is subunits)" if "subunit_count" in unknown else "")
            )
        elif 6 <= self.subunits <= MAX_SUBUNITS:
            try:
                _ = self.robot  # builds it, checking every value
            except ValueError as error:
                problems.append(f"robot parameters: {error}")
        if problems:
            raise ValueError("; ".join(problems))

    @property
    def robot(self) -> RobotParameters:
        """The robot's parameters: the defaults, with ``robot_params`` applied."""
        return RobotParameters(subunit_count=self.subunits, **self.robot_params)

    @property
    def integration(self) -> SimulationParameters:
        """How the physics is integrated: ``simulation`` with ``simulation_params``.

        A whole-numbered setting (substeps, iterations) takes a whole number only, as
        a float too (a TOML or JSON file gives 8.0 for 8). ValueError says what is
        refused.
        """
        kinds = {f.name: f.type for f in dataclasses.fields(SimulationParameters)}
        given: dict[str, float] = {}
        for name, value in self.simulation_params.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if kinds[name] is int:
                if not float(value).is_integer():
                    raise ValueError(f"{name} must be a whole number, got {value!r}")
                value = int(value)
            given[name] = value
        return dataclasses.replace(self.simulation, **given)  # type: ignore[arg-type]

    @property
    def rocking(self) -> bool:
        """Whether lifters rock: as asked, else on exactly in a corridor."""
        return self.arena == "corridor" if self.rock is None else self.rock


def read_robot_params(path: str | Path) -> dict[str, float]:
    """Robot (or simulation) parameters from a JSON or TOML file of ``name = value``.

    Raises ValueError naming the file and what is wrong with it; the names and values
    themselves are checked by ``ScenarioOptions``.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise ValueError(f"cannot read {path}: {error.strerror or error}") from None
    try:
        if path.suffix.lower() == ".toml":
            data: Any = tomllib.loads(text)
        else:
            data = json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as error:
        kind = "TOML" if path.suffix.lower() == ".toml" else "JSON"
        raise ValueError(f"{path} is not valid {kind}: {error}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a table of parameter = value")
    not_numbers = [
        name
        for name, value in data.items()
        if isinstance(value, bool) or not isinstance(value, int | float)
    ]
    if not_numbers:
        raise ValueError(f"{path}: {', '.join(not_numbers)} must be numbers")
    return {name: float(value) for name, value in data.items()}


def build_arena(options: ScenarioOptions) -> Arena:
    """The scenario's arena, given the options it owns (``Arena.SCENARIO_OPTIONS``)."""
    arena_options = {
        keyword: getattr(options, name)
        for name, keyword in scenario_options_of(options.arena).items()
    }
    return make_arena(options.arena, **arena_options)


def _within_a_turn(degrees: float) -> float:
    """The same rotation, within one turn.

    A huge angle (1e9°) loses the precision the loop's layout needs to close; angles
    within a turn are kept exactly as given.
    """
    return degrees if abs(degrees) <= 360.0 else math.remainder(degrees, 360.0)


def build_simulation(options: ScenarioOptions) -> Simulation:
    """The simulation for ``options`` at its initial state (what the world owns)."""
    return Simulation(
        options.robot,
        options.integration,
        build_arena(options),
        start=options.start,
        rotation_rad=initial_rotation_rad(options.seed)
        if options.rotation_deg is None
        else math.radians(_within_a_turn(options.rotation_deg)),
        failed=options.failed,
        seed=options.seed,
        jam_level=1.0 if options.start_jammed else 0.0,
    )


def build_task(options: ScenarioOptions) -> Task:
    """The task for ``options`` (what the coordinator runs); call ``start`` on it."""
    if options.shape is not None:
        return ShapeTask(
            options.shape, options.robot.subunit_spacing_m, options.target_m
        )
    tracking = algorithm1.TrackingOptions(
        align=options.align,
        jam=options.jam == "auto",
        rock=options.rocking,
        na_desired=options.na_desired,
    )
    target = options.target_m or build_arena(options).target_for(options.robot)
    return TrackingTask(
        target, tracking, options.cost, hold_jammed=options.jam == "always"
    )


def build(options: ScenarioOptions) -> tuple[Simulation, Task]:
    """The simulation and the task for ``options``, both at their initial state."""
    simulation = build_simulation(options)
    task = build_task(options)
    task.start(simulation.state())
    return simulation, task

"""A scenario: robot, arena, start and task from one set of checked options.

``bcsr sim``, the world process and the PettingZoo env all build their runs here, so the
same options mean the same run everywhere.
"""

import math
from dataclasses import dataclass, field

from bcsr.agents import paper
from bcsr.world.coordinator import algorithm1
from bcsr.world.coordinator.shapes import SHAPE_NAMES
from bcsr.agents.tracking import TRACKING_COSTS
from bcsr.world.physics.arenas import ARENAS, make_arena
from bcsr.world.physics.parameters import RobotParameters, SimulationParameters
from bcsr.world.physics.simulation import SEED_MAX, STARTS, Simulation, initial_rotation_rad
from bcsr.world.coordinator.tasks import ShapeTask, Task, TrackingTask


@dataclass(frozen=True)
class ScenarioOptions:
    """Everything that defines a run. Defaults: the paper's 12-subunit tracking test."""

    subunits: int = paper.SUBUNIT_COUNT_PROTOTYPE
    target_m: tuple[float, float] | None = None
    """None: the arena's default target (1.5 m ahead on the open floor)."""
    align: bool = False
    jam: bool = False
    rock: bool | None = None
    """Lifters rock at 0.2 Hz; None: on in a corridor, off elsewhere."""
    arena: str = "open"
    corridor_width_m: float = 0.4
    shape: str | None = None
    failed: tuple[int, ...] = ()
    seed: int | None = 0
    start: str = "circle"
    start_jammed: bool = False
    cost: str = "linearised"
    alignment_desired: float = paper.NORMALISED_ALIGNMENT_DESIRED_SIMULATION
    max_time_s: float = 300.0
    simulation: SimulationParameters = field(default_factory=SimulationParameters)

    def __post_init__(self) -> None:
        problems = []
        if self.subunits < 6:
            problems.append(f"subunits must be at least 6, got {self.subunits}")
        if self.arena not in ARENAS:
            problems.append(
                f"arena must be one of {', '.join(ARENAS)}, got {self.arena!r}"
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
        if self.target_m is not None and not all(map(math.isfinite, self.target_m)):
            problems.append(f"target must be finite, got {self.target_m}")
        if not (math.isfinite(self.max_time_s) and self.max_time_s > 0):
            problems.append(f"max time must be positive, got {self.max_time_s}")
        if not (math.isfinite(self.corridor_width_m) and self.corridor_width_m > 0):
            problems.append(
                f"corridor width must be positive, got {self.corridor_width_m}"
            )
        if not 0.0 < self.alignment_desired <= 1.0:
            problems.append("alignment_desired must be within (0, 1]")
        if problems:
            raise ValueError("; ".join(problems))

    @property
    def rocking(self) -> bool:
        """Whether lifters rock: as asked, else on exactly in a corridor."""
        return self.arena == "corridor" if self.rock is None else self.rock


def build_simulation(options: ScenarioOptions) -> Simulation:
    """The simulation for ``options`` at its initial state (what the world owns)."""
    robot = RobotParameters(subunit_count=options.subunits)
    arena_options = (
        {"width_m": options.corridor_width_m} if options.arena == "corridor" else {}
    )
    return Simulation(
        robot,
        options.simulation,
        make_arena(options.arena, **arena_options),
        start=options.start,
        rotation_rad=initial_rotation_rad(options.seed),
        failed=options.failed,
        jam_level=1.0 if options.start_jammed else 0.0,
    )


def build_task(options: ScenarioOptions) -> Task:
    """The task for ``options`` (what the coordinator runs); call ``start`` on it."""
    if options.shape is not None:
        spacing = RobotParameters(subunit_count=options.subunits).subunit_spacing_m
        return ShapeTask(options.shape, spacing, options.target_m)
    tracking = algorithm1.TrackingOptions(
        align=options.align,
        jam=options.jam,
        rock=options.rocking,
        alignment_desired=options.alignment_desired,
    )
    arena_options = (
        {"width_m": options.corridor_width_m} if options.arena == "corridor" else {}
    )
    target = (
        options.target_m or make_arena(options.arena, **arena_options).default_target_m
    )
    return TrackingTask(target, tracking, options.cost)


def build(options: ScenarioOptions) -> tuple[Simulation, Task]:
    """The simulation and the task for ``options``, both at their initial state."""
    simulation = build_simulation(options)
    task = build_task(options)
    task.start(simulation.state())
    return simulation, task

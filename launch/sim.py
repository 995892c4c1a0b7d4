"""``bcsr sim``: the paper's controller on the model, all in one process.

Each control tick: the coordinator's rule (the task) turns the tracked state into a
broadcast goal; every live subunit decides its η from its own pose and that goal with
``bcsr.agents.policy`` (the same function the agent process runs); the world applies them.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bcsr.world.coordinator.algorithm1 import centre_of_geometry
from bcsr.agents.policy import TrackingGoal, decide_all, target_direction_rad
from bcsr.launch.history import History
from bcsr.world.rendering import scenery_of
from bcsr.world.scenario import ScenarioOptions, build
from bcsr.world.physics.simulation import Simulation
from bcsr.world.coordinator.tasks import ShapeTask, Task, TrackingTask


@dataclass
class RunResult:
    """The run's summary (the JSON report) and its full history."""

    summary: dict[str, object]
    history: History


def _control_loop(
    simulation: Simulation,
    task: Task,
    history: History,
    max_ticks: int,
    progress: Callable[[float, dict[str, float]], None] | None,
) -> None:
    """Coordinate, decide and step until the task is done or time runs out.

    As in the distributed runtime, the coordinator's goal computed from tick k's state
    reaches the subunits with tick k + 1's frame (at tick 0 there is none yet, and
    every subunit lifts), while each subunit reads the robot's centre, for α, from the
    current frame.
    """
    n = simulation.subunit_count
    state = simulation.state()
    goal = None
    while True:
        status = task.update(state)
        live = ~state.failed
        centre = centre_of_geometry(state.positions_m).tolist()
        if goal is None:
            eta = np.zeros(n, dtype=np.int8)
        else:
            eta = np.array(
                decide_all(
                    state.positions_m.tolist(),
                    state.headings_rad.tolist(),
                    live.tolist(),
                    state.time_s,
                    goal,
                    centre,
                ),
                dtype=np.int8,
            )
        alpha = (
            target_direction_rad(centre, goal.target_m)
            if isinstance(goal, TrackingGoal)
            else None
        )
        history.append(
            state.time_s,
            state.positions_m,
            state.headings_rad,
            eta,
            state.failed,
            state.jam_level,
            alpha,
            {**status.metrics, **state.readouts},
            scenery_of(simulation.arena) if simulation.arena.bodies_to_draw() else None,
        )
        if progress is not None:
            progress(state.time_s, status.metrics)
        if status.done or simulation.ticks >= max_ticks:
            return
        pumps = np.full(n, goal is not None and goal.jam) & live
        state = simulation.step(eta, pumps)
        goal = status.goal


def run(
    options: ScenarioOptions,
    progress: Callable[[float, dict[str, float]], None] | None = None,
) -> RunResult:
    """Run the scenario until its task is done or ``options.max_time_s`` passes.

    Ctrl-C ends the run early but keeps what it recorded; the summary then says
    ``"interrupted": true``.
    """
    simulation, task = build(options)
    history = History(
        subunit_count=simulation.subunit_count,
        subunit_spacing_m=simulation.robot_parameters.subunit_spacing_m,
        walls=simulation.arena.walls(),
        cost=options.cost,
    )
    if isinstance(task, TrackingTask):
        history.target_m = task.target_m
    if isinstance(task, ShapeTask):
        history.desired_positions_m = task.assigned_m
    max_ticks = math.ceil(
        options.max_time_s / options.simulation.control_period_s - 1e-9
    )
    interrupted = False
    try:
        _control_loop(simulation, task, history, max_ticks, progress)
    except KeyboardInterrupt:
        interrupted = True
    state = simulation.state()
    summary: dict[str, object] = {
        "subunits": simulation.subunit_count,
        "seed": options.seed,
        "task": task.name,
        "arena": options.arena,
        **task.summary(state),
        "failed": sorted(int(i) for i in np.flatnonzero(state.failed)),
        "jam_level": state.jam_level,
        "interrupted": interrupted,
    }
    if isinstance(task, TrackingTask):
        summary["target_m"] = list(task.target_m)
    return RunResult(summary=summary, history=history)

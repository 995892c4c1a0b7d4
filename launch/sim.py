"""``bcsr sim``: the paper's controller on the model, all in one process.

Each control tick (``bcsr.world.runtime.local``): the coordinator's rule (the task)
turns the tracked state into a broadcast goal; every live subunit decides its η from its
own pose and that goal with ``bcsr.agents.policy`` (the same function the agent process
runs); the world applies them.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bcsr.agents.policy import TrackingGoal, target_direction_rad
from bcsr.launch.history import History
from bcsr.world.coordinator.algorithm1 import centre_of_geometry
from bcsr.world.coordinator.tasks import ShapeTask, TrackingTask
from bcsr.world.physics.simulation import Simulation
from bcsr.world.rendering import scenery_of
from bcsr.world.runtime.local import TickObserver, control_loop
from bcsr.world.scenario import ScenarioOptions, build


@dataclass
class RunResult:
    """The run's summary (the JSON report) and its full history."""

    summary: dict[str, object]
    history: History


def _recorder(
    simulation: Simulation,
    history: History,
    progress: Callable[[float, dict[str, float]], None] | None,
) -> TickObserver:
    """What ``bcsr sim`` keeps of each tick: the history, and the progress shown."""
    scenery = bool(simulation.arena.bodies_to_draw())

    def observe(state, status, eta, goal) -> None:
        alpha = (
            target_direction_rad(
                centre_of_geometry(state.positions_m).tolist(), goal.target_m
            )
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
            scenery_of(simulation.arena) if scenery else None,
        )
        if progress is not None:
            progress(state.time_s, status.metrics)

    return observe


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
        control_loop(
            simulation, task.update, max_ticks, _recorder(simulation, history, progress)
        )
    except KeyboardInterrupt:
        interrupted = True
    state = simulation.state()
    summary: dict[str, object] = {
        "subunits": simulation.subunit_count,
        "seed": options.seed,
        "task": task.name,
        "arena": options.arena,
        # The task's figures as the coordinator reports them, from the tracked poses:
        # what bcsr launch's coordinator sees, so the two summaries agree.
        **task.summary(simulation.tracked(state)),
        "failed": sorted(int(i) for i in np.flatnonzero(state.failed)),
        "jam_level": state.jam_level,
        "interrupted": interrupted,
    }
    if isinstance(task, TrackingTask):
        summary["target_m"] = list(task.target_m)
    return RunResult(summary=summary, history=history)

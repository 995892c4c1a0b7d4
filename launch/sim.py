"""``bcsr sim``: the paper's controller on the model, all in one process.

Each control tick: the coordinator's rule (the task) turns the tracked state into a
broadcast goal; every live subunit decides its η from its own pose and that goal with
``agents.policy`` (the same function the agent process runs); the world applies them.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pymunk

from agents.policy import TrackingGoal, decide
from launch.history import History
from world.scenario import ScenarioOptions, build
from world.simulation import Simulation


@dataclass
class RunResult:
    """The run's summary (the JSON report) and its full history."""

    summary: dict[str, object]
    history: History


def _scenery(simulation: Simulation) -> list[tuple[str, tuple[float, float], float, float]]:
    """Moving scenery for the pictures: (kind, position, angle, size)."""
    items = []
    for body in simulation.arena.bodies_to_draw():
        for shape in body.shapes:
            if isinstance(shape, pymunk.Circle):
                items.append(("circle", tuple(body.position), body.angle, shape.radius))
            elif isinstance(shape, pymunk.Poly):
                size = max(abs(v.x) for v in shape.get_vertices()) * 2.0
                items.append(("box", tuple(body.position), body.angle, size))
            elif isinstance(shape, pymunk.Segment):
                items.append(("plate", tuple(body.position), body.angle, shape.b.y - shape.a.y))
    return items


def run(
    options: ScenarioOptions,
    progress: Callable[[float, dict[str, float]], None] | None = None,
) -> RunResult:
    """Run the scenario until its task is done or ``options.max_time_s`` passes."""
    simulation, task = build(options)
    n = simulation.subunit_count
    history = History(subunit_count=n, walls=simulation.arena.walls())
    if hasattr(task, "target_m"):
        history.target_m = task.target_m
    if getattr(task, "assigned_m", None) is not None:
        history.desired_positions_m = task.assigned_m
    ids = np.arange(n)
    state = simulation.state()
    max_ticks = math.ceil(options.max_time_s / options.simulation.control_period_s - 1e-9)
    for _ in range(max_ticks + 1):
        status = task.update(state)
        live = ~state.failed
        eta = np.zeros(n, dtype=np.int8)
        eta[live] = decide(
            ids[live], state.positions_m[live], state.headings_rad[live], state.time_s,
            status.goal,
        )
        history.append(
            state, eta, status.metrics, simulation.robot.hinge_positions(), _scenery(simulation)
        )
        if progress is not None:
            progress(state.time_s, status.metrics)
        if status.done or len(history) > max_ticks:
            break
        pumps = np.full(n, status.goal.jam) & live
        state = simulation.step(eta, pumps)
    summary: dict[str, object] = {
        "subunits": n,
        "seed": options.seed,
        "task": "shape" if options.shape else "track",
        "arena": options.arena,
        **task.summary(state),
        "failed": sorted(int(i) for i in np.flatnonzero(state.failed)),
        "jam_level": state.jam_level,
    }
    if isinstance(status.goal, TrackingGoal):
        summary["target_m"] = list(task.target_m)  # type: ignore[attr-defined]
    return RunResult(summary=summary, history=history)

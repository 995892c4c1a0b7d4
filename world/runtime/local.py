"""The in-process runtime: the coordinator, every agent and the physics in one loop.

One tick is what the distributed runtime does over the bus, in the same order: the
coordinator's rule turns the tracked state (``Simulation.tracked``: the poses the
world publishes) into a goal; every live subunit decides its
η under the goal it holds (the one computed at the previous tick: at the first tick
none, and every subunit lifts) with ``bcsr.agents.policy``, the function every agent
process runs; the world applies the η and pumps for one control period. So a run here
and a lockstep run through real processes give the same trajectory. ``bcsr sim`` and
the experiments' rigs loop here; the PettingZoo env's local backend, whose η comes from
its policy, steps the same ``Simulation.step``.
"""

from collections.abc import Callable

import numpy as np

from bcsr.agents.policy import Goal, decide_all
from bcsr.world.coordinator.algorithm1 import centre_of_geometry
from bcsr.world.coordinator.tasks import TaskStatus
from bcsr.world.physics.simulation import Simulation, WorldState

TickObserver = Callable[[WorldState, TaskStatus, np.ndarray, "Goal | None"], None]
"""Called once a tick with the state, the coordinator's status, the η every subunit
chose and the goal it chose it under, before the physics steps."""


def agents_answer(
    state: WorldState, goal: Goal | None
) -> tuple[np.ndarray, np.ndarray]:
    """Every subunit's η and pump for ``state`` under ``goal``: what N agents answer.

    Failed subunits answer nothing (η 0, pump off); with no goal yet every subunit
    lifts with its pump off.
    """
    n = len(state.failed)
    if goal is None:
        return np.zeros(n, dtype=np.int8), np.zeros(n, dtype=bool)
    live = ~state.failed
    eta = np.array(
        decide_all(
            state.positions_m.tolist(),
            state.headings_rad.tolist(),
            live.tolist(),
            state.time_s,
            goal,
            centre_of_geometry(state.positions_m).tolist(),
        ),
        dtype=np.int8,
    )
    return eta, np.full(n, goal.jam) & live


def control_loop(
    simulation: Simulation,
    coordinate: Callable[[WorldState], TaskStatus],
    ticks: int,
    on_tick: TickObserver | None = None,
    goal: Goal | None = None,
) -> WorldState:
    """Coordinate, decide and step for up to ``ticks`` ticks, or until done.

    ``coordinate`` is the coordinator's rule for one tick (a task's ``update``).
    ``goal`` is the goal the subunits hold at the first tick (None: they have heard
    none yet, as at the start of a run). Returns the last state, which the loop
    observed but did not step from.
    """
    state = simulation.state()
    for tick in range(ticks + 1):
        # Everyone decides from the tracked poses; observers see the true state.
        seen = simulation.tracked(state)
        status = coordinate(seen)
        eta, pumps = agents_answer(seen, goal)
        if on_tick is not None:
            on_tick(state, status, eta, goal)
        if status.done or tick == ticks:
            break
        state = simulation.step(eta, pumps)
        goal = status.goal
    return state


def holding(goal: Goal) -> Callable[[WorldState], TaskStatus]:
    """A coordinator that broadcasts ``goal`` every tick and never ends the task."""
    status = TaskStatus(goal=goal, done=False)
    return lambda state: status

"""The PettingZoo env's in-process backend: the physics core in this process.

Its agents observe the tracked poses (``Simulation.tracked``), as the world publishes
them to the bus backend.
"""

import numpy as np

from bcsr.agents.policy import Goal
from bcsr.world.physics.simulation import Simulation, WorldState
from bcsr.world.rendering import Scenery, Wall, scenery_of
from bcsr.world.scenario import ScenarioOptions, build_simulation


class LocalBackend:
    """Steps a ``Simulation`` built from the env's scenario."""

    def __init__(self, scenario: ScenarioOptions) -> None:
        self.subunit_spacing_m = scenario.robot.subunit_spacing_m
        # Built now as well as at each reset, so pictures and walls exist before it.
        self._simulation: Simulation = build_simulation(scenario)
        self.max_ticks = 1  # the bus backend's; the env truncates by itself

    def reset(self, scenario: ScenarioOptions) -> WorldState:
        """A fresh simulation of ``scenario`` (its seed set); its first state."""
        self._simulation = build_simulation(scenario)
        return self._simulation.tracked(self._simulation.state())

    def step(self, eta: np.ndarray, pumps: np.ndarray, goal: Goal) -> WorldState:
        """One control tick with these η and pumps (``goal`` is for the bus).

        The state as the tracker sees it, as the bus backend's frames carry it.
        """
        return self._simulation.tracked(self._simulation.step(eta, pumps))

    def fail(self, subunit_ids: tuple[int, ...]) -> None:
        """These subunits fail from the next tick on."""
        self._simulation.fail(subunit_ids)

    def end_episode(self, goal: Goal) -> None:
        """Nothing to tell anyone in-process."""

    def walls(self) -> list[Wall]:
        """The arena's walls, for pictures."""
        return self._simulation.arena.walls()

    def scenery(self) -> Scenery:
        """The arena's moving scenery as it is now, for pictures."""
        arena = self._simulation.arena
        return scenery_of(arena) if arena.bodies_to_draw() else []

    def close(self) -> None:
        """Nothing held."""

"""The interface every task offers to a runner (in-process, distributed or the env)."""

from dataclasses import dataclass, field

from bcsr.agents.policy import Goal
from bcsr.world.physics.simulation import WorldState


@dataclass(frozen=True)
class TaskStatus:
    """The coordinator's view after one tick."""

    goal: Goal
    done: bool
    metrics: dict[str, float] = field(default_factory=dict)


class Task:
    """Turns tracked states into broadcast goals."""

    name = "task"

    def start(self, state: WorldState) -> None:
        """Called once with the initial state."""

    def update(self, state: WorldState) -> TaskStatus:
        """Goal to broadcast for this state, whether the task is done, and metrics."""
        raise NotImplementedError

    def summary(self, state: WorldState) -> dict[str, float | bool | str | None]:
        """Figures describing the outcome, for the run's JSON report."""
        raise NotImplementedError

"""Tasks for the coordinator.

What the coordinator broadcasts each tick, when the task is done, what it measures.
One small module each, like the arenas; the physics core knows none of them.

A task sees only the tracked state (poses, failed set, jam level), as the coordinator
process does, and returns a goal for the subunits. It never sets a subunit's η.
"""

from bcsr.world.coordinator.tasks.base import Task, TaskStatus
from bcsr.world.coordinator.tasks.shape import ShapeTask
from bcsr.world.coordinator.tasks.tracking import TrackingTask

__all__ = ["ShapeTask", "Task", "TaskStatus", "TrackingTask"]

"""Target tracking, optionally with alignment, jamming and corridor rocking (Alg. 1)."""

import math

from bcsr.agents.policy import TrackingGoal, target_direction_rad
from bcsr.agents.tracking import TrackingCost
from bcsr.world.coordinator import algorithm1
from bcsr.world.coordinator.tasks.base import Task, TaskStatus
from bcsr.world.physics.simulation import WorldState


class TrackingTask(Task):
    """Reach ``target_m``: done when any subunit is within 15 cm of it."""

    name = "track"

    def __init__(
        self,
        target_m: tuple[float, float],
        options: algorithm1.TrackingOptions,
        cost: TrackingCost = "linearised",
        hold_jammed: bool = False,
    ) -> None:
        """``hold_jammed``: every pump on from the first goal (the ``always`` jam)."""
        self.target_m = (float(target_m[0]), float(target_m[1]))
        if not all(math.isfinite(v) for v in self.target_m):
            raise ValueError(f"target must be finite, got {target_m}")
        self.options = options
        self.cost = cost
        self.hold_jammed = hold_jammed
        self._jammed = hold_jammed
        self._initial_distance_m = math.nan
        self._reached_at_s: float | None = None

    def centroid_distance_m(self, state: WorldState) -> float:
        """Distance from the robot's centre of geometry to the target."""
        centre = algorithm1.centre_of_geometry(state.positions_m)
        return float(math.dist(centre, self.target_m))

    def start(self, state: WorldState) -> None:
        """Note the initial distance and whether the robot starts jammed."""
        # A robot that starts jammed (the failure test's jammed circle) stays jammed.
        self._jammed = self.hold_jammed or state.jam_level > 0.0
        self._reached_at_s = None
        self._initial_distance_m = self.centroid_distance_m(state)

    def update(self, state: WorldState) -> TaskStatus:
        """Broadcast the target direction and Algorithm 1's modes; done on arrival."""
        centre = algorithm1.centre_of_geometry(state.positions_m).tolist()
        offset = (self.target_m[0] - centre[0], self.target_m[1] - centre[1])
        alpha = target_direction_rad(centre, self.target_m)
        mode = algorithm1.algorithm1_mode(
            state.headings_rad, alpha, self.options, self._jammed
        )
        self._jammed = mode.jam
        done = algorithm1.target_reached(state.positions_m, self.target_m)
        if done and self._reached_at_s is None:
            self._reached_at_s = state.time_s
        goal = TrackingGoal(
            target_m=self.target_m,
            lifters=mode.lifters,
            jam=mode.jam,
            cost=self.cost,
        )
        metrics = {
            "normalised_alignment": mode.normalised_alignment,
            "distance_m": math.hypot(*offset),
            "f_active": algorithm1.active_driving_fraction(
                state.headings_rad, alpha, ~state.failed
            ),
        }
        return TaskStatus(goal=goal, done=done, metrics=metrics)

    def summary(self, state: WorldState) -> dict[str, float | bool | str | None]:
        """Whether the target was reached, the mean approach speed and the final NA."""
        alpha = algorithm1.target_direction_rad(state.positions_m, self.target_m)
        final_distance = self.centroid_distance_m(state)
        elapsed = state.time_s
        speed = (
            (self._initial_distance_m - final_distance) / elapsed
            if elapsed > 0
            else 0.0
        )
        return {
            "reached": self._reached_at_s is not None,
            "time_s": elapsed,
            "initial_distance_m": self._initial_distance_m,
            "final_distance_m": final_distance,
            "mean_speed_mps": speed,
            "final_na": algorithm1.normalised_alignment_of(state.headings_rad, alpha),
            "final_shape_rms_m": None,
        }

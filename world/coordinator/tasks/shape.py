"""Shape formation (Fig 9): the loop takes a circle, line, C or triangle outline."""

from collections import deque
from collections.abc import Sequence
from typing import cast

import numpy as np

from bcsr.agents.policy import ShapeGoal
from bcsr.agents.shape_control import STEP_LENGTH_M, heading_projection_m
from bcsr.world.coordinator import shapes
from bcsr.world.coordinator.tasks.base import Task, TaskStatus
from bcsr.world.physics.simulation import WorldState

Rows = Sequence[Sequence[float]]

SETTLE_TIME_S = 3.0
"""The shape is settled once every subunit has been inside its 2 cm deadband, so that
eq (11) commands no subunit to move, for this long: three of the shape law's 1 s steps,
so a subunit that merely passes through its deadband is not taken as settled."""

STALL_WINDOW_S = 10.0
STALL_IMPROVEMENT_M = 0.001
"""The shape has also stopped changing when its RMS error improved by less than 1 mm in
10 s: a subunit whose error lies across its heading cannot remove it, and drives on."""

FORMED_RMS_M = 0.05
"""A shape counts as formed within 5 cm RMS: under a third of the subunit spacing."""


class ShapeTask(Task):
    """Form ``shape`` centred on ``center_m`` (default: where the robot starts).

    With no ``orientation_rad`` the outline is turned to fit the starting pose best.
    """

    name = "shape"

    def __init__(
        self,
        shape: shapes.ShapeName,
        spacing_m: float,
        center_m: tuple[float, float] | None = None,
        orientation_rad: float | None = None,
    ) -> None:
        if shape not in shapes.SHAPE_NAMES:
            raise ValueError(
                f"unknown shape {shape!r}; expected one of {shapes.SHAPE_NAMES}"
            )
        self.shape = shape
        self.spacing_m = spacing_m
        self.center_m = center_m
        self.orientation_rad = orientation_rad
        self.assigned_m = np.zeros((0, 2))
        self._settled_since_s: float | None = None
        self._rms_history: deque[tuple[float, float]] = deque()
        self._finished = False

    def start(self, state: WorldState) -> None:
        """Fit the shape's outline to the starting pose and fix the assignment."""
        # The coordinator fixes the assignment once, fitted to the starting pose.
        if self.orientation_rad is None:
            self.assigned_m = shapes.fit_shape(
                state.positions_m, self.shape, self.spacing_m, self.center_m
            )
        else:
            center = self.center_m or tuple(state.positions_m.mean(axis=0))
            desired = shapes.shape_positions(
                self.shape,
                len(state.positions_m),
                self.spacing_m,
                center,
                self.orientation_rad,
            )
            rotation = shapes.nearest_rotation(state.positions_m, desired)
            self.assigned_m = shapes.assign(desired, rotation)
        self._settled_since_s = None
        self._rms_history.clear()
        self._finished = False

    def update(self, state: WorldState) -> TaskStatus:
        """Broadcast the assignment; done once the shape has settled or stalled."""
        inside = all(
            abs(heading_projection_m(position, heading, desired)) <= STEP_LENGTH_M / 2.0
            for position, heading, desired, failed in zip(
                state.positions_m.tolist(),
                state.headings_rad.tolist(),
                self.assigned_m.tolist(),
                state.failed.tolist(),
                strict=True,
            )
            if not failed
        )
        if not inside:
            self._settled_since_s = None
        elif self._settled_since_s is None:
            self._settled_since_s = state.time_s
        rms = shapes.shape_rms_error_m(state.positions_m, self.assigned_m)
        self._rms_history.append((state.time_s, rms))
        while self._rms_history[0][0] < state.time_s - STALL_WINDOW_S - 1e-9:
            self._rms_history.popleft()
        settled = (
            self._settled_since_s is not None
            and state.time_s - self._settled_since_s >= SETTLE_TIME_S - 1e-9
        )
        stalled = (
            state.time_s >= STALL_WINDOW_S - 1e-9
            and max(r for _, r in self._rms_history) - rms < STALL_IMPROVEMENT_M
        )
        done = settled or stalled
        self._finished = done
        return TaskStatus(
            # The subunits read their rows of the array as they would a list's.
            goal=ShapeGoal(desired_positions_m=cast(Rows, self.assigned_m)),
            done=done,
            metrics={"shape_rms_m": rms},
        )

    def summary(self, state: WorldState) -> dict[str, float | bool | str | None]:
        """Report whether the shape formed within 5 cm RMS, and its final RMS error."""
        rms = shapes.shape_rms_error_m(state.positions_m, self.assigned_m)
        return {
            "reached": self._finished and rms <= FORMED_RMS_M,
            "time_s": state.time_s,
            "mean_speed_mps": None,
            "final_na": None,
            "final_shape_rms_m": rms,
            "shape": self.shape,
        }

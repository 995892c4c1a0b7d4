"""What the overhead tracker sees: every subunit's pose, with the tracker's error.

The subunits decide from tracked poses (§II: an overhead camera tracks every subunit's
pose, and control runs off that), not from the true ones. A fiducial tracker's error is
small and white from frame to frame: AprilTag poses from an overhead webcam carry about
1° of heading and a few millimetres of position error (Olson 2011, "AprilTag: a robust
and flexible visual fiducial system", ICRA; Abbas et al. 2019, Sensors 19:5480; a
1080p camera over a 2 m stage is about 1 mm a pixel). It matters where a subunit's
heading lies near a role's edge: the error flips it between puller and lifter, which
is one of the "external disturbances" that make the real robot's path less uniform
(§IV) and its NA wander without alignment (Fig 10).

The error is seeded (its own stream of the trial's seed) and drawn once a control
period, so every reader of one tick sees the same poses and a run is reproduced
exactly, in one process or through the bus. Seed ``None`` is the nominal robot: a
perfect tracker.
"""

import numpy as np
from numpy.typing import NDArray

from bcsr.world.physics.parameters import SimulationParameters

TRACKER_STREAM = 2
"""The seed's stream for the tracker's error (the motors draw from stream 1)."""


class Tracker:
    """The tracker's error on N subunits' poses, one draw per control period."""

    def __init__(
        self, subunits: int, parameters: SimulationParameters, seed: int | None
    ) -> None:
        self._rng = (
            None if seed is None else np.random.default_rng([int(seed), TRACKER_STREAM])
        )
        self._heading_sigma_rad = parameters.tracker_heading_noise_rad
        self._position_sigma_m = parameters.tracker_position_noise_m
        self._subunits = subunits
        self.next_frame()

    def next_frame(self) -> None:
        """Draw the error of the next tracked frame (once a control period)."""
        n = self._subunits
        if self._rng is None:
            self.position_error_m = np.zeros((n, 2))
            self.heading_error_rad = np.zeros(n)
            return
        self.position_error_m = self._rng.normal(0.0, self._position_sigma_m, (n, 2))
        self.heading_error_rad = self._rng.normal(0.0, self._heading_sigma_rad, n)

    def seen(
        self, positions_m: NDArray[np.float64], headings_rad: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The true poses as this frame's tracker reports them."""
        seen_positions_m = positions_m + self.position_error_m
        return seen_positions_m, headings_rad + self.heading_error_rad

"""What a run leaves behind: every control tick's state, goal and commands.

Pictures and reports are drawn from it after the run. It holds only what the controller
saw and did (poses, η, the goal's α), so a run recorded from the distributed runtime
makes the same History; anything derived (hinges, roles) is computed when drawing.
"""

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from bcsr.world.rendering import Scenery, hinge_positions_m


@dataclass
class History:
    """Per-tick records, appended as the run goes."""

    subunit_count: int
    subunit_spacing_m: float
    target_m: tuple[float, float] | None = None
    walls: list[tuple[tuple[float, float], tuple[float, float]]] = field(
        default_factory=list
    )
    desired_positions_m: NDArray[np.float64] | None = None
    cost: str = "linearised"
    times_s: list[float] = field(default_factory=list)
    positions_m: list[NDArray[np.float64]] = field(default_factory=list)
    headings_rad: list[NDArray[np.float64]] = field(default_factory=list)
    eta: list[NDArray[np.int8]] = field(default_factory=list)
    target_direction_rad: list[float | None] = field(default_factory=list)
    failed: list[NDArray[np.bool_]] = field(default_factory=list)
    jam_level: list[float] = field(default_factory=list)
    metrics: dict[str, list[float]] = field(default_factory=dict)
    scenery: list[Scenery] = field(default_factory=list)

    def append(
        self,
        time_s: float,
        positions_m: NDArray[np.float64],
        headings_rad: NDArray[np.float64],
        eta: NDArray[np.int8],
        failed: NDArray[np.bool_],
        jam_level: float,
        target_direction_rad: float | None,
        metrics: dict[str, float],
        scenery: Scenery | None = None,
    ) -> None:
        """Record one tick: the state the controller saw and what it commanded."""
        self.times_s.append(time_s)
        self.positions_m.append(positions_m)
        self.headings_rad.append(headings_rad)
        self.eta.append(eta)
        self.failed.append(failed)
        self.jam_level.append(jam_level)
        self.target_direction_rad.append(target_direction_rad)
        for key, value in metrics.items():
            self.metrics.setdefault(key, []).append(float(value))
        self.scenery.append(scenery or [])

    def __len__(self) -> int:
        return len(self.times_s)

    def hinge_positions_m(self, tick: int) -> NDArray[np.float64]:
        """Where each hinge is at ``tick``."""
        return hinge_positions_m(
            self.positions_m[tick], self.headings_rad[tick], self.subunit_spacing_m
        )

    def lifters(self, tick: int) -> NDArray[np.bool_]:
        """Which subunits are lifters at ``tick``.

        Tracking's role, or η = 0 for shapes.
        """
        from bcsr.agents.tracking import tracking_eta

        alpha = self.target_direction_rad[tick]
        if alpha is None:
            return self.eta[tick] == 0
        return np.array(
            [
                tracking_eta(heading - alpha, self.cost) == 0  # type: ignore[arg-type]
                for heading in self.headings_rad[tick].tolist()
            ]
        )

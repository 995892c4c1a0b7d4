"""What a run leaves behind: every control tick's state, goal and commands, in memory.

Pictures and reports are drawn from it after the run.
"""

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from world.simulation import WorldState


@dataclass
class History:
    """Per-tick arrays, appended as the run goes."""

    subunit_count: int
    target_m: tuple[float, float] | None = None
    walls: list[tuple[tuple[float, float], tuple[float, float]]] = field(
        default_factory=list
    )
    desired_positions_m: NDArray[np.float64] | None = None
    times_s: list[float] = field(default_factory=list)
    positions_m: list[NDArray[np.float64]] = field(default_factory=list)
    headings_rad: list[NDArray[np.float64]] = field(default_factory=list)
    hinge_positions_m: list[NDArray[np.float64]] = field(default_factory=list)
    eta: list[NDArray[np.int8]] = field(default_factory=list)
    lifters: list[NDArray[np.bool_]] = field(default_factory=list)
    failed: list[NDArray[np.bool_]] = field(default_factory=list)
    jam_level: list[float] = field(default_factory=list)
    metrics: dict[str, list[float]] = field(default_factory=dict)
    scenery: list[list[tuple[str, tuple[float, float], float, float]]] = field(
        default_factory=list
    )

    def append(
        self,
        state: WorldState,
        eta: NDArray[np.int8],
        lifters: NDArray[np.bool_],
        metrics: dict[str, float],
        hinge_positions_m: NDArray[np.float64],
        scenery: list[tuple[str, tuple[float, float], float, float]],
    ) -> None:
        """Record one tick: the state the controller saw and what it commanded."""
        self.times_s.append(state.time_s)
        self.positions_m.append(state.positions_m)
        self.headings_rad.append(state.headings_rad)
        self.hinge_positions_m.append(hinge_positions_m)
        self.eta.append(np.asarray(eta, dtype=np.int8).copy())
        self.lifters.append(np.asarray(lifters, dtype=bool).copy())
        self.failed.append(state.failed)
        self.jam_level.append(state.jam_level)
        for key, value in {**metrics, **state.readouts}.items():
            self.metrics.setdefault(key, []).append(float(value))
        self.scenery.append(scenery)

    def __len__(self) -> int:
        return len(self.times_s)

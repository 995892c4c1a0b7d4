"""The plant: what the world's tick loop drives, simulated or real.

The tick loop (``bcsr.world.runtime.tick_loop``) reads poses, the jam level and the
failed set from its plant, applies every subunit's command for one control period,
and fails or restores subunits as their agents leave and come back. The pymunk
``Simulation`` is one plant; the hardware bridge's robot is another. Neither the tick
loop, the liveliness handling, the recording nor the protocol knows which it drives.
"""

from collections.abc import Iterable
from typing import Any, Protocol

import numpy as np

MAX_TIME_S = 30 * 86_400.0
"""The longest run a world, a bridge or a scenario may ask for (``--max-time``): 30 days
of the robot's own time. The paper's longest experiment lasts 600 s and a soak test
hours; a month is far past both, and still a run someone could mean (in realtime it
lasts a month). Beyond some bound a run's tick count overflows (``1e308`` s) or it
never ends (``1e300`` s is 1e301 ticks)."""


class Plant(Protocol):
    """A robot that takes η and pump commands once a control period."""

    time_s: float
    """The plant's clock: control periods stepped × the period."""
    jam_level: float
    """0 (soft) to 1 (jammed); a real robot's is estimated from its pumps."""
    jam_estimated: bool
    """Whether ``jam_level`` is an estimate (a real robot's) rather than the model's."""

    @property
    def failed(self) -> np.ndarray:
        """(N,) bool: subunits failed (no drive, no vibration, pump off)."""
        ...

    @property
    def subunit_count(self) -> int:
        """N."""
        ...

    @property
    def control_period_s(self) -> float:
        """How long one ``step`` lasts."""
        ...

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every subunit's position (N, 2) in metres and heading (N,) in radians.

        As the tracker sees them: what the world publishes.
        """
        ...

    def recorded_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """The poses a recording keeps, as ``poses``.

        The model's true ones, or, for the real robot, whose truth nobody has, the
        tracker's.
        """
        ...

    def step(
        self,
        eta: np.ndarray,
        pumps_on: np.ndarray,
        stopped: np.ndarray | None = None,
    ) -> Any:
        """Apply each subunit's η (−1, 0, +1) and pump for one control period.

        ``stopped`` marks subunits told to stop safely for this period (no drive, no
        vibration), as failed ones are.
        """
        ...

    def pose_ages_s(self) -> np.ndarray | None:
        """How old each subunit's pose is, in seconds; None where poses are exact."""
        ...

    def command_arrived(
        self, subunit_id: int, eta: int, pump_on: bool, safe_stop: bool
    ) -> None:
        """An agent's command as it arrives (a real robot acts on it at once).

        Called from the command subscriber's callback: it must only hand the command
        over, never block. ``step`` still applies the tick's commands.
        """
        ...

    def take_events(self) -> list[tuple[str, int | None, str]]:
        """Failures the plant found itself, and recoveries, since the last call.

        Each is (kind, subunit id, detail): a real unit's link down or its tag lost.
        """
        ...

    def fail(self, subunit_ids: Iterable[int]) -> None:
        """Fail these subunits from now on (their agent left)."""
        ...

    def restore(self, subunit_ids: Iterable[int]) -> None:
        """Bring failed subunits back (their agent rejoined)."""
        ...

    def recording_header(self) -> dict[str, Any]:
        """What a recording needs to draw this plant's runs (spacing, walls)."""
        ...

"""The real robot as the world's plant: unit links for commands, a tracker for poses.

``HardwarePlant`` is what ``bcsr bridge`` runs the world's tick loop around, in the
simulation's place (``bcsr.world.runtime.plant.Plant``). What differs from a
simulation, and where:

- **Poses** are the tracker's: each unit's tag, turned by its heading offset to the
  outward heading the control laws expect. A tag unseen keeps its last pose and ages;
  frames carry every pose's age.
- **Commands go out as they arrive** (``command_arrived``), not at the next tick: a
  real motor should not wait 0.1 s for the world's clock. Each tick's ``step`` then
  restates every unit's command from what the tick loop decided (watchdog stops and
  failures included).
- **Failures have reasons of their own**: a unit whose link is down ("link down") or
  whose tag has not been seen for ``tag_timeout_s`` ("not tracked") is failed until it
  recovers, besides subunits whose agent left; each change is an event.
- **The jam level is estimated** from the pumps commanded, through the jamming model
  (``bcsr.world.physics.jamming``), and frames say so.
- **One mode per packet:** while a subunit's pump is wanted and the membrane is not yet
  jammed, its unit pumps instead of driving (``ModeTable.pump_first``).
"""

import math
import time
from collections.abc import Iterable
from typing import Any

import numpy as np

from bcsr.world.hardware.config import RobotConfig
from bcsr.world.hardware.tracker import Tracker
from bcsr.world.hardware.units import UnitLinks
from bcsr.world.physics.jamming import next_jam_level
from bcsr.world.physics.parameters import RobotParameters

LINK_DOWN = "link down"
NOT_TRACKED = "not tracked"


class HardwarePlant:
    """The robot's units and tracker, as a ``Plant``."""

    jam_estimated = True

    def __init__(
        self,
        config: RobotConfig,
        links: UnitLinks,
        tracker: Tracker,
        robot_parameters: RobotParameters | None = None,
    ) -> None:
        self.config = config
        self.links = links
        self.tracker = tracker
        # Only its jamming transition times are used: the estimate's model.
        self.parameters = robot_parameters or RobotParameters()
        n = config.subunit_count
        self.units = sorted(config.units, key=lambda u: u.id)
        self.time_s = 0.0
        self.jam_level = 0.0
        self._agent_failed = np.zeros(n, dtype=bool)
        self._reasons: list[str | None] = [None] * n
        self._events: list[tuple[str, int | None, str]] = []
        self._started_at = time.monotonic()
        self._positions = np.zeros((n, 2))
        self._headings = np.zeros(n)
        self._seen_at = np.full(n, -math.inf)
        self._offsets_rad = np.radians([u.heading_offset_deg for u in self.units])
        self._wanted: list[tuple[int, bool, bool]] = [(0, False, True)] * n
        self.refresh(announce=False)

    # ------------------------------------------------------------------ Plant
    @property
    def subunit_count(self) -> int:
        """N."""
        return self.config.subunit_count

    @property
    def control_period_s(self) -> float:
        """The tick: the robot file's ``rates.control_period_s``."""
        return self.config.rates.control_period_s

    @property
    def failed(self) -> np.ndarray:
        """Failed: its agent left, its link is down, or its tag is lost."""
        return self._agent_failed | np.array([r is not None for r in self._reasons])

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """The tracker's latest poses (each unit's last seen, if lost)."""
        self.refresh()
        return self._positions.copy(), self._headings.copy()

    def recorded_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """The tracker's poses: the real robot's truth is nobody's (``Plant``)."""
        return self.poses()

    def pose_ages_s(self) -> np.ndarray:
        """How old each pose is; a tag never seen counts from the bridge's start."""
        now = time.monotonic()
        seen = np.where(np.isfinite(self._seen_at), self._seen_at, self._started_at)
        return now - seen

    def command_arrived(
        self, subunit_id: int, eta: int, pump_on: bool, safe_stop: bool
    ) -> None:
        """An agent's command, sent to its unit at once (unless the subunit failed)."""
        if not 0 <= subunit_id < self.subunit_count:
            return
        self._wanted[subunit_id] = (eta, pump_on, safe_stop)
        self._send(subunit_id, fresh=True)

    def step(
        self,
        eta: np.ndarray,
        pumps_on: np.ndarray,
        stopped: np.ndarray | None = None,
    ) -> None:
        """Restate every unit's command for the next period; advance the estimate.

        The tick loop paces the ticks (realtime); this returns at once.
        """
        failed = self.failed
        stops = np.zeros(self.subunit_count, bool) if stopped is None else stopped
        for i in range(self.subunit_count):
            self._wanted[i] = (int(eta[i]), bool(pumps_on[i]), bool(stops[i]))
            self._send(i)
        pumping = int(np.count_nonzero(np.asarray(pumps_on, bool) & ~failed & ~stops))
        self.jam_level = next_jam_level(
            self.jam_level,
            pumping,
            self.subunit_count,
            self.control_period_s,
            self.parameters.jam_transition_s,
            self.parameters.unjam_transition_s,
        )
        self.time_s += self.control_period_s

    def fail(self, subunit_ids: Iterable[int]) -> None:
        """Their agents left: all-off to their units now."""
        for i in subunit_ids:
            self._agent_failed[int(i)] = True
            self._send(int(i))

    def restore(self, subunit_ids: Iterable[int]) -> None:
        """Their agents are back (a unit still down stays failed for its reason)."""
        for i in subunit_ids:
            self._agent_failed[int(i)] = False

    def take_events(self) -> list[tuple[str, int | None, str]]:
        """Failures and recoveries of links and tags since the last call."""
        events, self._events = self._events, []
        return events

    def recording_header(self) -> dict[str, Any]:
        """What a recording needs to draw this robot's runs."""
        return {
            "spacing_m": self.config.subunit_spacing_m,
            "control_period_s": self.control_period_s,
            "walls": [],
            "plant": "hardware",
        }

    # ------------------------------------------------------------------ the rest
    def ready(self) -> list[str]:
        """What is still missing before a run can start (empty when nothing is)."""
        self.refresh(announce=False)
        return [
            f"unit {unit.id} ({reason})"
            for unit, reason in zip(self.units, self._reasons, strict=True)
            if reason is not None
        ]

    def refresh(self, announce: bool = True) -> None:
        """Read the tracker and the links: poses, and failures with their reasons."""
        poses = self.tracker.poses()
        now = time.monotonic()
        timeout = self.config.rates.tag_timeout_s
        for i, unit in enumerate(self.units):
            pose = poses.get(unit.tag)
            if pose is not None:
                self._positions[i] = (pose.x_m, pose.y_m)
                self._headings[i] = _wrapped(pose.heading_rad + self._offsets_rad[i])
                self._seen_at[i] = pose.seen_at_s
            if not self.links.link_up(unit.id):
                reason: str | None = LINK_DOWN
            elif now - self._seen_at[i] > timeout:
                reason = NOT_TRACKED
            else:
                reason = None
            if reason != self._reasons[i]:
                previous, self._reasons[i] = self._reasons[i], reason
                if announce:
                    if reason is not None:
                        self._events.append(("failed", i, reason))
                    else:
                        self._events.append(("rejoined", i, f"{previous}: recovered"))
                self._send(i)

    def _send(self, i: int, fresh: bool = False) -> None:
        modes = self.config.modes
        eta, pump_on, stop = self._wanted[i]
        if self._agent_failed[i] or self._reasons[i] is not None or stop:
            speed, mode = 0, modes.off
        elif pump_on and modes.pump_first and self.jam_level < 1.0:
            speed, mode = modes.pump_speed, modes.pump
        elif eta == 0:
            speed, mode = modes.vibrate_speed, modes.vibrate
        else:
            forward = eta * self.units[i].drive_sign > 0
            speed = modes.drive_speed
            mode = modes.forward if forward else modes.backward
        self.links.command(self.units[i].id, speed, mode, fresh)

    def close(self) -> None:
        """All-off to every unit (repeatedly), then stop the links and the tracker."""
        try:
            self.links.close()
        finally:
            self.tracker.close()


def _wrapped(angle_rad: float) -> float:
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))

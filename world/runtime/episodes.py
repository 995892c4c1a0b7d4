"""The episode server: a lockstep world that runs one episode per reset, for the env.

``bcsr world --clock lockstep --serve`` serves the PettingZoo env's bus backend, which
speaks for every agent and for the coordinator. Each reset names its seed (or
rotation), failed subunits, length and surroundings; the server builds a fresh plant
for it and runs it as the tick loop runs any run.
"""

import dataclasses
import json
import math
import time
from collections.abc import Callable

import zenoh

from bcsr.agents import protocol
from bcsr.world.runtime.plant import Plant
from bcsr.world.runtime.recording import Recorder
from bcsr.world.runtime.tick_loop import (
    JOIN_TIMEOUT_S,
    LOCKSTEP_TIMEOUT_S,
    WorldProcess,
    log,
)
from bcsr.world.scenario import ScenarioOptions


class EpisodeServer(WorldProcess):
    """A lockstep world whose episodes each start with a reset, until stopped."""

    serving = True

    def __init__(
        self,
        session: zenoh.Session,
        keys: protocol.Keys,
        scenario: ScenarioOptions,
        build_plant: Callable[[ScenarioOptions], Plant],
        recorder: Recorder | None = None,
        lockstep_timeout_s: float = LOCKSTEP_TIMEOUT_S,
    ) -> None:
        """Serve episodes of ``scenario``; ``build_plant`` makes each one's plant."""
        self.scenario = scenario
        self.build_plant = build_plant
        self._refusals: list[str] = []
        super().__init__(
            session,
            keys,
            build_plant(scenario),
            "lockstep",
            set(),
            scenario.max_time_s,
            recorder,
            lockstep_timeout_s=lockstep_timeout_s,
        )

    def _presence(self) -> None:
        """Apply liveliness changes, and say on the bus which resets were refused."""
        super()._presence()
        with self._condition:
            refusals, self._refusals = self._refusals, []
        for refusal in refusals:
            self.event("refused", None, refusal)

    def _on_reset(self, sample: zenoh.Sample) -> None:
        """The reset subscriber's callback: note the request, wake the tick loop."""
        decoded = protocol.decode_reset(
            sample.payload.to_bytes(), self.plant.subunit_count
        )
        with self._condition:
            if decoded.message is None:
                self._drop(str(sample.key_expr), decoded.error)
                return
            unservable = self._unservable(decoded.message)
            if unservable:  # well formed, but not an episode this world can run
                self.dropped += 1
                log.warning("dropped reset %d: %s", decoded.message.seq, unservable)
                # Said on the bus too, so the env can tell its user at once; by the
                # tick loop, as no zenoh call is made inside a callback.
                self._refusals.append(f"reset {decoded.message.seq}: {unservable}")
                self._condition.notify_all()
                return
            self._reset_pending = decoded.message
            self._condition.notify_all()

    def _unservable(self, reset: protocol.ResetMessage) -> str:
        """Why this world cannot start the episode ``reset`` asks for ("" if it can)."""
        if reset.subunits and reset.subunits != self.plant.subunit_count:
            return (
                f"it asks for {reset.subunits} subunits; this world has "
                f"{self.plant.subunit_count} (--subunits)"
            )
        try:
            self._episode_scenario(reset)
        except ValueError as error:
            return str(error)
        return ""

    def _episode_scenario(self, reset: protocol.ResetMessage) -> ScenarioOptions:
        """The scenario of the episode ``reset`` asks for (ValueError if none)."""
        return dataclasses.replace(
            self.scenario,
            seed=reset.seed,
            rotation_deg=reset.rotation_deg,
            failed=tuple(reset.failed),
            arena=reset.arena,
            corridor_width_m=reset.corridor_width_m,
            start=reset.start,
            start_jammed=reset.start_jammed,
            robot_params=dict(reset.robot_params),
        )

    def serve(self, join_timeout_s: float = JOIN_TIMEOUT_S) -> None:
        """Serve episodes until stopped: each starts with a reset and runs as ``run``.

        For the PettingZoo env's bus backend, which speaks for every agent and for the
        coordinator. An episode ends when a goal says done, after the reset's
        ``max_ticks``, or when the next reset comes.
        """
        while self.running:
            reset = self._next_reset()
            if reset is None:
                break
            self._begin_episode(reset, join_timeout_s)
            self._episode()
            self.event("ended", None, json.dumps(self.statistics()))
        self.event("stopped", None, json.dumps(self.statistics()))

    def _next_reset(self) -> protocol.ResetMessage | None:
        while self.running:
            self._presence()
            with self._condition:
                if self._reset_pending is not None:
                    reset, self._reset_pending = self._reset_pending, None
                    return reset
                if not self.presence.pending():
                    self._condition.wait(0.5)
        return None

    def _begin_episode(
        self, reset: protocol.ResetMessage, join_timeout_s: float
    ) -> None:
        """A fresh robot for ``reset``; wait until every live subunit's agent is."""
        scenario = self._episode_scenario(reset)
        period = scenario.simulation.control_period_s
        with self._condition:
            self.plant = self.build_plant(scenario)
            n = self.plant.subunit_count
            self.latest = [None] * n
            self.received_at = [-math.inf] * n
            self.goal = None
            self.outcome = None
            self.max_time_s = reset.max_ticks * period
            self.episode = reset.seq
            self._first_seq = self._next_seq
        # The reset says who is live; liveliness may not have caught up yet.
        expected = set(range(n)) - set(reset.failed)
        deadline = time.monotonic() + join_timeout_s
        while (
            self.running and self._reset_pending is None and time.monotonic() < deadline
        ):
            self._presence()
            if expected <= self.alive and self.coordinator_alive:
                break
            self.presence.wait(min(0.1, max(0.0, deadline - time.monotonic())))
        self.started = True
        if self.recorder is not None:
            self.recorder.write({"kind": "episode", **reset.to_wire()})
        self.event("episode", None, f"{reset.seq} seed {reset.seed}")

"""The world's tick loop: state frames out, the agents' commands in, the plant advanced.

Each control tick it publishes a state frame, gathers the agents' commands and advances
its plant (``bcsr.world.runtime.plant.Plant``: the simulation, or the hardware
bridge's robot). Two clocks:

- ``realtime``: a tick every 0.1 s of wall time; each subunit runs on its latest
  command, and one whose commands are older than the command watchdog stops (no drive,
  no vibration), as a real subunit would without a controller.
- ``lockstep``: a tick advances as soon as every live agent has answered it and the
  coordinator's goal for it has arrived, or after a timeout that is counted and
  reported; runs as fast as the processes allow and gives exactly the trajectory of
  ``bcsr sim`` with the same options.

A subunit whose agent's liveliness token drops, or whose agent never joined, is failed:
no drive, no vibration, pump off. When its agent comes back, it rejoins.
"""

import collections
import json
import logging
import math
import threading
import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import zenoh

from bcsr.agents import protocol
from bcsr.agents.bus import Inbox, guarded
from bcsr.agents.stopping import on_stop_signals
from bcsr.world.coordinator.algorithm1 import centre_of_geometry
from bcsr.world.runtime.plant import Plant
from bcsr.world.runtime.recording import Recorder

log = logging.getLogger("bcsr.world")

JOIN_TIMEOUT_S = 20.0
"""How long the world waits for every expected agent and the coordinator before its
first tick; subunits whose agent has not joined by then start failed."""

JOIN_NOTICE_S = 3.0
"""How often a world still waiting for its agents says so."""

LOCKSTEP_TIMEOUT_S = 1.0
"""Longest a lockstep tick waits for the live agents' commands (a subunit without one
is stopped for the tick), and then for the coordinator's goal, before it counts a
timeout."""

OUTCOME_WAIT_S = 5.0
"""Longest the world lingers after the task's last goal, for the coordinator's
outcome."""

LATENCY_SAMPLES = 100_000
"""The command latencies kept for the run's p50/p99: the latest ones, so a day-long
realtime run does not grow without bound (12 agents fill it in 14 minutes)."""

COMMAND_WATCHDOG_S = 0.5
"""Realtime: a subunit whose latest command is older than this stops: five control
periods without word from its controller."""

MAX_TIMEOUT_S = 86_400.0
"""The longest ``--join-timeout`` and ``--lockstep-timeout`` of a world or a bridge: a
day. Either is a wait for processes that are late or gone; a day outlasts any start-up
or stall someone waits out on purpose (a debugger at a breakpoint included). Python's
thread waits overflow past ``threading.TIMEOUT_MAX`` (about 9.2e9 s), which ``1e308``
was."""


CLAIM_PENDING_S = 5.0
"""How long a subunit granted to an agent stays its own before the agent announces
itself (its liveliness token): an agent that died in between frees it after this."""

HOLD_REPEAT_S = 1.0
"""How often a held world says again that it holds."""

HOLD_TIMEOUT_S = 60.0
"""Longest a lockstep world holds a frame for the launcher's faults: long enough for a
restarted agent or coordinator to start on a loaded machine (a few seconds)."""


class Claim(NamedTuple):
    """Whom the world granted a subunit to, and since when."""

    session: str | None
    """The agent's zenoh session id (None: announced without a claim, as the env's)."""
    granted_at_s: float
    """``time.monotonic()`` of the grant (or of the token, if announced unclaimed)."""
    announced: bool
    """Whether the agent's liveliness token has been seen."""


class StopOnSignals:
    """SIGTERM and SIGINT end a world's loop cleanly, whenever they come.

    Installed before the world announces itself (its liveliness token): whoever sees
    the token may stop it at once, and must find it ready to stop. A signal that
    comes before the world exists is kept in ``requested`` and applied by ``attach``.
    """

    def __init__(self) -> None:
        self.requested = threading.Event()
        self.world: WorldProcess | None = None
        on_stop_signals(self._stop)

    def _stop(self) -> None:
        self.requested.set()
        if self.world is not None:
            self.world.running = False
            self.world.presence.wake()

    def attach(self, world: "WorldProcess") -> None:
        """From now on a signal stops ``world``; one that came already stops it now."""
        self.world = world
        if self.requested.is_set():
            world.running = False


class WorldProcess:
    """The tick loop around a plant, on the bus."""

    serving = False
    """Whether episodes come from resets (``EpisodeServer``)."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: protocol.Keys,
        plant: Plant,
        clock: str,
        expected: set[int],
        max_time_s: float,
        recorder: Recorder | None = None,
        lockstep_timeout_s: float = LOCKSTEP_TIMEOUT_S,
        command_watchdog_s: float = COMMAND_WATCHDOG_S,
        hold_at_s: Sequence[float] = (),
    ) -> None:
        self.session = session
        self.keys = keys
        self.plant = plant
        self.lockstep = clock == "lockstep"
        self.expected = expected
        self.max_time_s = max_time_s
        self.recorder = recorder
        self.lockstep_timeout_s = lockstep_timeout_s
        self.command_watchdog_s = command_watchdog_s
        # Lockstep: simulated times at which to hold for the launcher's faults.
        self.holds = sorted(hold_at_s) if self.lockstep else []
        self.resumes = Inbox(keep_latest=False)
        n = plant.subunit_count
        self.alive: set[int] = set()
        self.coordinator_alive = False
        self.dropped = 0
        # Well-formed messages refused as implausible, by reason: on an insecure bus,
        # the trace of somebody else speaking for a role (docs/security.md).
        self.refused: collections.Counter[str] = collections.Counter()
        self._refusals_told: set[tuple[str, str]] = set()
        self._drops_told: set[str] = set()
        self.lockstep_timeouts = 0
        self.running = True
        self.outcome: dict | None = None
        self.ran_out_of_time = False
        self.goal: protocol.GoalMessage | None = None
        self.latest: list[protocol.CommandMessage | None] = [None] * n
        self.latencies_s: collections.deque[float] = collections.deque(
            maxlen=LATENCY_SAMPLES
        )
        self.received_at = [-math.inf] * n
        self._agent_ids = {keys.command(i): i for i in range(n)}
        # The open tick: its number, when its frame went out, and (lockstep) whose
        # answers it still waits for. Commands and goals are taken in their zenoh
        # callbacks, which wake the tick loop only when the tick is complete: one
        # wake-up per tick instead of one per message.
        self._open_seq = -1
        self._published_at = 0.0
        self._pending: set[int] = set()
        self._goal_due = False
        self._awaiting = "agents"  # or "goal": what the tick loop waits for
        # Serving episodes: frame numbers run on across episodes, so a command or goal
        # that answers a frame of an earlier episode can never be taken for this one.
        self.episode = 0
        self._next_seq = 0
        self._first_seq = 0  # the current episode's first frame
        # A reset waiting to start the next episode (only a serving world takes any).
        self._reset_pending: protocol.ResetMessage | None = None
        self._condition = threading.Condition()
        self.presence = Inbox(keep_latest=False, condition=self._condition)
        self.outcomes = Inbox(keep_latest=True, condition=self._condition)
        self._claims: dict[int, Claim] = {}  # by subunit
        liveliness = session.liveliness()
        self._claim_queryable = session.declare_queryable(keys.all_claims)
        self._declared: list[Any] = [
            liveliness.declare_token(keys.alive_world),
            liveliness.declare_subscriber(
                keys.alive_agents, self._on_agent_token, history=True
            ),
            liveliness.declare_subscriber(
                keys.alive_coordinator, self.presence.callback, history=True
            ),
            session.declare_subscriber(
                keys.all_commands, guarded(self._on_command, self._error)
            ),
            session.declare_subscriber(keys.goal, guarded(self._on_goal, self._error)),
            session.declare_subscriber(keys.outcome, self.outcomes.callback),
            session.declare_subscriber(keys.resume, self.resumes.callback),
            session.declare_subscriber(
                keys.reset, guarded(self._on_reset, self._error)
            ),
            # Only this process publishes state and events: any from another session
            # is somebody posing as the world (access control, on a secure bus, keeps
            # them from ever arriving). Resets, under world/ too, are the env's.
            *(
                session.declare_subscriber(
                    key,
                    self._on_foreign_world_message,
                    allowed_origin=zenoh.Locality.REMOTE,
                )
                for key in (keys.state, keys.event)
            ),
        ]
        self.state_publisher = session.declare_publisher(keys.state, express=True)
        self.event_publisher = session.declare_publisher(keys.event)
        self._claim_server = threading.Thread(
            target=self._serve_claims, name="claims", daemon=True
        )
        self._claim_server.start()

    # ------------------------------------------------------------------ claims
    def _on_agent_token(self, sample: zenoh.Sample) -> None:
        """An agent's token came or went: its claim is announced, or freed."""
        subunit = self.keys.agent_id_of(str(sample.key_expr))
        if subunit is not None:
            with self._condition:
                claim = self._claims.get(subunit)
                if sample.kind == zenoh.SampleKind.PUT:
                    session = claim.session if claim else None
                    self._claims[subunit] = Claim(session, time.monotonic(), True)
                elif claim is not None and claim.announced:
                    del self._claims[subunit]
        self.presence.callback(sample)

    def _serve_claims(self) -> None:
        """Answer agents' claims one at a time, on a thread of ours.

        Not in a callback: the replies are zenoh calls, which callbacks must not make.
        """
        try:
            for query in self._claim_queryable:
                self._answer_claim(query)
                del query  # a query ends (for its asker) only once dropped
        except zenoh.ZError:
            pass  # undeclared: the world is closing

    def _answer_claim(self, query: zenoh.Query) -> None:
        key = str(query.key_expr)
        payload = query.payload.to_bytes() if query.payload is not None else b""
        claim = protocol.decode_claim(payload, self.plant.subunit_count).message
        with self._condition:
            if claim is None or self.keys.agent_id_of(key) != claim.subunit_id:
                self._drop(key, "a malformed claim")
                reply = protocol.ClaimReply(False, "a malformed claim")
            else:
                reply = self._decide_claim(claim.subunit_id, claim.session)
        query.reply(query.key_expr, protocol.encode(reply))

    def _decide_claim(self, subunit: int, session: str) -> protocol.ClaimReply:
        """Grant ``subunit`` to ``session`` unless another agent holds it.

        The caller holds the condition: one claim is decided at a time.
        """
        now = time.monotonic()
        claim = self._claims.get(subunit)
        if claim is not None and claim.session != session:
            if claim.announced or now - claim.granted_at_s < CLAIM_PENDING_S:
                return protocol.ClaimReply(
                    False, f"subunit {subunit} already has a live agent"
                )
        announced = claim is not None and claim.session == session and claim.announced
        self._claims[subunit] = Claim(session, now, announced)  # a repeat keeps it
        return protocol.ClaimReply(True)

    def _drop(self, key: str, reason: str) -> None:
        """Count a malformed message (the caller holds the condition).

        Warns once per key, so that a flood neither goes unseen nor floods the log.
        """
        self.dropped += 1
        if key not in self._drops_told:
            self._drops_told.add(key)
            log.warning(
                "dropped a malformed message on %s: %s (all are counted in the "
                "stopped event; more on this key are logged at DEBUG)",
                key,
                reason,
            )
        else:
            log.debug("dropped a malformed message on %s: %s", key, reason)

    def _refuse(self, reason: str, key: str) -> None:
        """Count a refused message (the caller holds the condition); warn once."""
        self.refused[reason] += 1
        if (reason, key) not in self._refusals_told:
            self._refusals_told.add((reason, key))
            log.warning(
                "refused a message on %s: %s (counted from now on)", key, reason
            )

    def _on_foreign_world_message(self, sample: zenoh.Sample) -> None:
        with self._condition:
            self._refuse("another session publishes as the world", str(sample.key_expr))

    def _error(self, error: Exception) -> None:
        with self._condition:
            self.dropped += 1
        log.exception("message dropped: %s", error)

    # ------------------------------------------------------------------ events
    def event(self, kind: str, subunit_id: int | None, detail: str = "") -> None:
        """Publish an event (and record and log it), stamped with both clocks."""
        message = protocol.EventMessage(
            kind, subunit_id, self.plant.time_s, time.time(), detail
        )
        self.event_publisher.put(protocol.encode(message))
        if self.recorder is not None:
            self.recorder.write({"kind": "event", **message.to_wire()})
        log.info("%s %s %s", kind, "" if subunit_id is None else subunit_id, detail)

    def _plant_events(self) -> None:
        """Publish what the plant found itself: a real unit's link or tag lost."""
        for kind, subunit_id, detail in self.plant.take_events():
            self.event(kind, subunit_id, detail)

    def _presence(self) -> None:
        """Apply liveliness changes: agents joining, leaving, coming back."""
        for key, _, kind in self.presence.drain():
            if key == self.keys.alive_coordinator:
                alive = kind == zenoh.SampleKind.PUT
                if alive != self.coordinator_alive and self.started:
                    if not alive:
                        # Nobody computes goals now: relaying the last one would
                        # drive the robot on past its target. With no goal every
                        # subunit lifts and holds still, until a coordinator is back.
                        with self._condition:
                            self.goal = None
                    self.event(
                        "coordinator_" + ("joined" if alive else "lost"),
                        None,
                        "liveliness token " + ("declared" if alive else "dropped"),
                    )
                self.coordinator_alive = alive
                continue
            subunit = self.keys.agent_id_of(key)
            if subunit is None or subunit >= self.plant.subunit_count:
                with self._condition:
                    self._drop(key, "a token of no subunit of this robot")
                continue
            if kind == zenoh.SampleKind.PUT:
                self.alive.add(subunit)
                if self.plant.failed[subunit] and self.started:
                    self.plant.restore([subunit])
                    self.event("rejoined", subunit)
            else:
                self.alive.discard(subunit)
                if not self.plant.failed[subunit]:
                    self.plant.fail([subunit])
                    self.event("failed", subunit, "liveliness token dropped")

    def _on_command(self, sample: zenoh.Sample) -> None:
        """The command subscriber's callback: keep each subunit's newest command."""
        key = str(sample.key_expr)
        decoded = protocol.decode_command(
            sample.payload.to_bytes(), self.plant.subunit_count
        )
        command = decoded.message
        with self._condition:
            if command is None or self._agent_ids.get(key) != command.subunit_id:
                self._drop(key, decoded.error or "its id is not its key's")
                return
            current = self.latest[command.subunit_id]
            if command.state_seq > self._open_seq:
                # Taking it would shut out every genuine command until the world's
                # frames caught up with its number: for ever, for a huge one.
                self._refuse("answers a frame not yet sent", key)
                return
            if current is not None and command.state_seq < current.state_seq:
                return  # overtaken by a newer one
            if command.state_seq < self._first_seq:
                return  # answers a frame of an earlier episode
            if (
                current is not None
                and command.state_seq == current.state_seq
                and command.seq != current.seq
                and not command.safe_stop  # stopping is always taken
            ):
                # An agent answers each frame once: a second answer has a second
                # sender.
                self._refuse("a second answer to one frame", key)
                return
            now = time.monotonic()
            self.latest[command.subunit_id] = command
            self.received_at[command.subunit_id] = now
            if not self.lockstep:
                self.plant.command_arrived(
                    command.subunit_id, command.eta, command.pump_on, command.safe_stop
                )
            if command.state_seq == self._open_seq:
                if not command.safe_stop:
                    self.latencies_s.append(now - self._published_at)
                self._pending.discard(command.subunit_id)
                self._notify_if_complete()

    def _on_goal(self, sample: zenoh.Sample) -> None:
        """The goal subscriber's callback: keep the coordinator's newest goal."""
        decoded = protocol.decode_goal(sample.payload.to_bytes())
        goal = decoded.message
        with self._condition:
            if goal is None:
                self._drop(str(sample.key_expr), decoded.error)
                return
            key = str(sample.key_expr)
            if goal.state_seq > self._open_seq:
                self._refuse("computed from a frame not yet sent", key)
                return
            # Newest by the frame it answers, which the world bounds, rather than by
            # the coordinator's own count (which one forged goal could set for ever,
            # and a restarted coordinator starts over).
            if self.goal is not None and goal.state_seq < self.goal.state_seq:
                return
            if goal.state_seq < self._first_seq:
                return  # computed from a frame of an earlier episode
            if (
                self.goal is not None
                and goal.state_seq == self.goal.state_seq
                and goal.seq != self.goal.seq
            ):
                self._refuse("a second goal for one frame", key)
                return
            self.goal = goal
            if goal.state_seq >= self._open_seq:
                self._goal_due = False
                self._notify_if_complete()

    def _on_reset(self, sample: zenoh.Sample) -> None:
        """The reset subscriber's callback: this world serves no episodes; drop it."""
        with self._condition:
            self._drop(
                str(sample.key_expr), "this world serves no episodes (no --serve)"
            )

    def _notify_if_complete(self) -> None:
        if self.lockstep and not self._still_awaited():
            self._condition.notify_all()

    # ------------------------------------------------------------------ loop
    started = False
    wall_s = 0.0
    frames_published = 0

    def join(self, timeout_s: float) -> None:
        """Wait for the expected agents and the coordinator, then fail the absent."""
        started = time.monotonic()
        deadline = started + timeout_s
        next_word = started + JOIN_NOTICE_S
        while self.running and time.monotonic() < deadline:
            self._presence()
            if self.expected <= self.alive and self.coordinator_alive:
                break
            if time.monotonic() >= next_word:
                # Said at the default log level: a world started by hand must not
                # look hung while it waits for processes nobody started.
                log.warning(
                    "waiting for %s (%.0f s left of --join-timeout)",
                    self._missing(),
                    deadline - time.monotonic(),
                )
                next_word += JOIN_NOTICE_S
            self.presence.wait(min(0.1, max(0.0, deadline - time.monotonic())))
        self._presence()
        if not (self.expected <= self.alive and self.coordinator_alive):
            log.warning("starting without %s", self._missing())
        for subunit in range(self.plant.subunit_count):
            if subunit not in self.alive and not self.plant.failed[subunit]:
                self.plant.fail([subunit])
                self.event("failed", subunit, "never joined")
        self._plant_events()
        self.started = True
        self.event("started", None, f"{len(self.alive)} agents")

    def _missing(self) -> str:
        """Who the world still waits for, in words."""
        missing = sorted(self.expected - self.alive)
        parts = []
        if missing:
            ids = ", ".join(map(str, missing[:12])) + (
                " …" if len(missing) > 12 else ""
            )
            parts.append(f"{len(missing)} agent{'s' * (len(missing) > 1)} ({ids})")
        if not self.coordinator_alive:
            parts.append("the coordinator")
        return " and ".join(parts) or "nobody"

    def frame(self, seq: int) -> protocol.StateFrame:
        """The state frame ``seq`` of the plant as it is now."""
        plant = self.plant
        positions, headings = plant.poses()
        ages = plant.pose_ages_s()
        x, y = positions.T.tolist()
        centre_x, centre_y = centre_of_geometry(positions).tolist()
        return protocol.StateFrame(
            seq=seq,
            time_s=plant.time_s,
            x_m=x,
            y_m=y,
            heading_rad=headings.tolist(),
            centre_m=(centre_x, centre_y),
            failed=np.flatnonzero(plant.failed).tolist(),
            jam_level=plant.jam_level,
            goal=self.goal,
            dropped=self.dropped,
            lockstep=self.lockstep,
            episode=self.episode,
            wall_time_s=None if ages is None else time.time(),
            pose_age_s=None if ages is None else ages.tolist(),
            jam_estimated=plant.jam_estimated,
        )

    def _open(self, seq: int) -> None:
        """Open tick ``seq``: from now on its answers are counted."""
        with self._condition:
            self._open_seq = seq
            self._published_at = time.monotonic()
            self._pending = {
                i
                for i in self.alive
                if not self.plant.failed[i]
                and ((latest := self.latest[i]) is None or latest.state_seq < seq)
            }
            # The coordinator's goal for this tick, too: it says whether the task
            # ended here, so the run stops on the same tick as ``bcsr sim``.
            self._goal_due = self.coordinator_alive and (
                self.goal is None or self.goal.state_seq < seq
            )
            self._awaiting = "agents"

    def _await(self, seq: int, awaiting: str, deadline: float) -> None:
        """Lockstep: wait until tick ``seq`` is answered, or time out at ``deadline``.

        ``awaiting``: ``"agents"`` (every live agent's command) or ``"goal"`` (the
        coordinator's goal).
        """
        while True:
            self._presence()
            with self._condition:
                self._awaiting = awaiting
                # Liveliness may have changed who is waited for.
                self._pending &= {i for i in self.alive if not self.plant.failed[i]}
                self._goal_due = self._goal_due and self.coordinator_alive
                if not self._still_awaited() or self._reset_pending is not None:
                    return
                remaining = deadline - time.monotonic()
                if self.serving:
                    # Serving: the env answers every frame, however long its policy
                    # takes; only its leaving (the coordinator's token) ends the wait.
                    if not self.coordinator_alive or not self.running:
                        return
                    remaining = 0.5
                elif remaining <= 0 or not self.running:
                    self.lockstep_timeouts += 1
                    log.warning(
                        "tick %d: no answer from %s in time",
                        seq,
                        sorted(self._pending) if awaiting == "agents" else "the goal",
                    )
                    return
                if not self.presence.pending():
                    self._condition.wait(remaining)

    def _hold(self, seq: int) -> None:
        """Hold frame ``seq`` until the launcher's faults due now have landed.

        Says ``holding`` (the event's detail is ``seq``), takes the launcher's
        ``ResumeMessage`` for ``seq``, then waits until every liveliness change it
        names has been seen and applied: a killed agent is failed, and a restarted
        one restored, before this frame, in every run alike.
        """
        while self.holds and self.plant.time_s >= self.holds[0] - 1e-9:
            self.holds.pop(0)
        deadline = time.monotonic() + HOLD_TIMEOUT_S
        resume = None
        while resume is None and self.running and time.monotonic() < deadline:
            # Said again every second: a launcher that missed it (its subscription
            # still on its way at the first tick) hears the next.
            self.event("holding", None, str(seq))
            item = self.resumes.get(min(HOLD_REPEAT_S, deadline - time.monotonic()))
            if item is None:
                continue
            decoded = protocol.decode_resume(item[1], self.plant.subunit_count)
            if decoded.message is None:
                with self._condition:
                    self._drop(item[0], decoded.error)
            elif decoded.message.seq == seq:
                resume = decoded.message
        if resume is None:
            log.warning("frame %d: no word from the launcher; going on", seq)
            return

        def landed() -> bool:
            coordinator = {"gone": False, "back": True}.get(resume.coordinator)
            return (
                not set(resume.gone) & self.alive
                and set(resume.back) <= self.alive
                and coordinator in (None, self.coordinator_alive)
            )

        while self.running and time.monotonic() < deadline:
            self._presence()
            if landed():
                return
            self.presence.wait(min(0.1, max(0.0, deadline - time.monotonic())))
        log.warning("frame %d: the launcher's faults did not all land", seq)

    def _still_awaited(self) -> bool:
        if self._awaiting == "agents":
            return bool(self._pending)
        return self._goal_due

    def _wait_until(self, deadline: float) -> None:
        """Realtime: wait for the end of the tick.

        Liveliness changes are applied as they come, so a failure is detected within
        milliseconds rather than at the next tick.
        """
        while True:
            self._presence()
            with self._condition:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not self.running:
                    return
                if not self.presence.pending():
                    self._condition.wait(remaining)

    def _apply(self, seq: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self.plant.subunit_count
        eta = np.zeros(n, dtype=np.int8)
        pumps = np.zeros(n, dtype=bool)
        stopped = np.ones(n, dtype=bool)
        now = time.monotonic()
        with self._condition:
            latest = list(self.latest)
        for i, command in enumerate(latest):
            if command is None or command.safe_stop:
                continue
            if self.lockstep and command.state_seq != seq:
                continue
            if (
                not self.lockstep
                and now - self.received_at[i] > self.command_watchdog_s
            ):
                continue
            eta[i], pumps[i], stopped[i] = command.eta, command.pump_on, False
        return eta, pumps, stopped

    def run(self) -> None:
        """Tick the world until the task ends, an outcome arrives, or time runs out.

        Each tick publishes a state frame, gathers and applies the agents' commands,
        records the tick and steps the plant. Publishes a ``stopped`` event with
        the run's statistics at the end.
        """
        self._episode()
        self._await_outcome()
        self.event("stopped", None, json.dumps(self.statistics()))

    def _episode(self) -> None:
        period = self.plant.control_period_s
        seq = self._next_seq
        next_tick = time.monotonic()
        started = time.monotonic()
        self.frames_published = 0
        self.ran_out_of_time = False
        while self.running and self._reset_pending is None:
            if self.holds and self.plant.time_s >= self.holds[0] - 1e-9:
                self._hold(seq)
            with self._condition:
                frame = self.frame(seq)
            self._open(seq)
            self.state_publisher.put(protocol.encode(frame))
            self.frames_published += 1
            if self.lockstep:
                self._await(seq, "agents", time.monotonic() + self.lockstep_timeout_s)
                if self._reset_pending is not None or (
                    self.serving and not self.coordinator_alive
                ):
                    break
            else:
                # Commands arrive in their callbacks meanwhile; each subunit runs on
                # its latest.
                self._wait_until(next_tick + period)
            eta, pumps, stopped = self._apply(seq)
            self._record(frame, eta)
            if self._out_of_time(frame):
                # The coordinator ends its task on this same frame and sends its
                # outcome: ``_await_outcome`` waits for it.
                self.ran_out_of_time = True
                break
            self.plant.step(eta, pumps, stopped)
            self._plant_events()
            if self.lockstep:
                # The coordinator computes its goal while we step: waiting for it only
                # now keeps it off the critical path. If it says the task ended at this
                # frame, the step just taken is never published.
                self._await(seq, "goal", time.monotonic() + self.lockstep_timeout_s)
            if self._task_ended(frame):
                break
            if self.serving and not self.coordinator_alive:
                log.warning("the env left during episode %d: it ends", self.episode)
                break
            seq += 1
            next_tick += period
            if time.monotonic() > next_tick + period:
                next_tick = time.monotonic()  # fell behind: do not try to catch up
        self._next_seq = seq + 1
        self.wall_s = time.monotonic() - started

    def statistics(self) -> dict[str, Any]:
        """Figures of the run, for ``bcsr bench runtime`` and the logs."""
        latencies = sorted(self.latencies_s)

        def percentile(q: float) -> float | None:
            if not latencies:
                return None
            return latencies[min(len(latencies) - 1, int(q * len(latencies)))]

        return {
            "ticks": self.frames_published,
            "wall_s": self.wall_s,
            "ticks_per_s": self.frames_published / self.wall_s if self.wall_s else 0.0,
            "latency_p50_s": percentile(0.50),
            "latency_p99_s": percentile(0.99),
            "dropped": self.dropped,
            "refused": dict(self.refused),
            "lockstep_timeouts": self.lockstep_timeouts,
            # A signal (SIGTERM, Ctrl-C) ended the run before its task or time did.
            "stopped_by_signal": not self.running,
        }

    def _await_outcome(self) -> None:
        """After the coordinator's last goal or the run's last frame, await its outcome.

        Clients reach each other through this process, so leaving at once could drop
        the outcome on its way to the launcher. Once it has arrived here it has also
        been routed on. A run that ends by time ends the coordinator's task on the
        same frame, so its outcome is due then too.
        """
        ended_by_task = self.goal is not None and self.goal.done
        ended_by_time = self.ran_out_of_time and self.coordinator_alive
        if self.outcome is not None or not (ended_by_task or ended_by_time):
            return
        deadline = time.monotonic() + OUTCOME_WAIT_S
        while self.outcome is None and time.monotonic() < deadline and self.running:
            item = self.outcomes.get(max(0.0, deadline - time.monotonic()))
            if item is not None:
                decoded = protocol.decode_outcome(item[1])
                if decoded.message is not None:
                    self.outcome = decoded.message.summary

    def _task_ended(self, frame: protocol.StateFrame) -> bool:
        """The coordinator's goal for ``frame`` says done, or its outcome came."""
        if (
            self.goal is not None
            and self.goal.done
            and self.goal.state_seq == frame.seq
        ):
            return True
        item = self.outcomes.get(0)
        if item is not None:
            decoded = protocol.decode_outcome(item[1])
            with self._condition:
                if decoded.message is None:
                    self._drop(item[0], decoded.error)
                elif self.goal is None or not self.goal.done:
                    # The coordinator reports only after its goal said done: this
                    # outcome is not the coordinator's.
                    self._refuse("an outcome before the task ended", item[0])
                else:
                    self.outcome = decoded.message.summary
                    return True
        return False

    def _out_of_time(self, frame: protocol.StateFrame) -> bool:
        return frame.time_s >= self.max_time_s - 1e-9

    def _record(self, frame: protocol.StateFrame, eta: np.ndarray) -> None:
        """Record the frame (with the goal it carries) and the η applied to it.

        With the plant's recorded poses: the model's true ones, where the frame
        published the tracker's (``Plant.recorded_poses``). Called before the plant
        steps, so they are the frame's tick's.
        """
        if self.recorder is not None:
            positions, headings = self.plant.recorded_poses()
            x, y = positions.T.tolist()
            self.recorder.write(
                {
                    **frame.to_wire(),
                    "x": x,
                    "y": y,
                    "th": headings.tolist(),
                    "kind": "frame",
                    "eta": eta.tolist(),
                }
            )

    def close(self) -> None:
        """Undeclare the subscribers, the claims' queryable and the token."""
        for declared in self._declared:
            declared.undeclare()
        self._claim_queryable.undeclare()
        self._claim_server.join(timeout=5)

"""``bcsr agent --id I``: one subunit's own process.

It hears the world's state frames, decides its η with the control laws
(``bcsr.agents.policy``), switches its own pump, and publishes its command. It holds a
liveliness token, so the world notices at once when it dies. It imports neither pymunk,
pettingzoo nor numpy: it could run on the subunit's own microcontroller board.

Per state frame: decide under the goal the frame carries (the world relays the
coordinator's latest goal in every frame, so an agent hears one message per tick), with
α from the frame's centre of geometry. With no state frame for longer than the watchdog
it commands a safe stop (no drive, no vibration, pump off) and keeps doing so until
frames come back.
"""

import argparse
import logging
import math
import sys
import threading
import time
from collections.abc import Sequence

import zenoh

from bcsr.agents import protocol
from bcsr.agents.bus import (
    add_process_arguments,
    bus_options,
    configure_logging,
    guarded,
    open_session,
    waiting_notice,
)
from bcsr.agents.policy import Goal, decide
from bcsr.agents.stopping import on_stop_signals

log = logging.getLogger("bcsr.agent")

WATCHDOG_S = 2.0
"""No state frame for this long and the agent commands a safe stop. Longer than the
world's lockstep timeout (1 s), so a slow neighbour holding up a lockstep tick does not
stop everyone, and far shorter than the time a subunit takes to travel its own size."""

WORLD_GONE_S = 60.0
"""An agent whose world has been gone this long exits (code 3): the launcher that
started it may be gone too, and an agent must never outlive its robot's run."""

CLAIM_PATIENCE_S = 2.0
"""How long an agent refused its id keeps asking: long enough for the world to see a
killed predecessor's token go (milliseconds), far shorter than a live rival lasts."""

CLAIM_NOTICE_S = 5.0
"""How often an agent waiting for a world to grant its id says so."""


class Agent:
    """One subunit's decision loop on the bus.

    The one zenoh callback in bcsr that publishes, a measured exception
    (``docs/protocol.md``, "Where publishing happens"): the state subscriber's callback
    decodes the frame, decides, and publishes the command. zenoh-python warns that a
    zenoh call made inside a callback may deadlock; this callback makes one, a ``put``
    on a publisher declared before the subscriber, with zenoh's default congestion
    control (drop), which drops a message rather than block. Handing each frame to a
    loop thread instead costs a second thread wake-up per tick: 4 % of the lockstep
    ticks at N = 12 through a zenoh ring channel, 12 % through an ``Inbox``. The main
    thread keeps the watchdog, and a lock keeps its safe stops and the callback apart.
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: protocol.Keys,
        subunit_id: int,
        watchdog_s: float = WATCHDOG_S,
        world_gone_s: float = WORLD_GONE_S,
    ) -> None:
        self.session = session
        self.world_gone_s = world_gone_s
        # When the world was last seen going (None: it is there). From the start, in
        # case it goes before our token subscription reports it: then no DELETE comes.
        self.world_gone_since: float | None = time.monotonic()
        self.gave_up = False
        self.keys = keys
        self.subunit_id = subunit_id
        self.watchdog_s = watchdog_s
        self.dropped = 0
        self.commands_sent = 0
        self.last_seq = -1
        self.safe_stopped = False
        # The watchdog's clock: the last frame answered, or the last safe stop sent.
        self._last_word_at = time.monotonic()
        self._lock = threading.Lock()  # the callback and the watchdog both publish
        self._stopping = threading.Event()
        self._decoder = protocol.SubunitViewDecoder(subunit_id)
        self._encoder = protocol.CommandEncoder(subunit_id)
        self._policy_goal: Goal | None = None
        self._frames = protocol.SequenceWindow()
        # Before the subscriber, and with the default congestion control (drop): the
        # callback's put never blocks (see the class docstring).
        self.publisher = session.declare_publisher(
            keys.command(subunit_id), express=True
        )
        self._subscribers = [
            session.declare_subscriber(keys.state, guarded(self.on_state, self._error)),
            session.liveliness().declare_subscriber(
                keys.alive_world, self.on_world_presence, history=True
            ),
        ]

    def _error(self, error: Exception) -> None:
        self.dropped += 1
        log.exception("state frame not answered: %s", error)

    def publish(self, state_seq: int, eta: int, pump_on: bool, safe_stop: bool) -> None:
        """Publish this subunit's command answering state frame ``state_seq``."""
        self.publisher.put(
            self._encoder.encode(self.commands_sent, state_seq, eta, pump_on, safe_stop)
        )
        self.commands_sent += 1

    def on_state(self, sample: zenoh.Sample) -> None:
        """The state subscriber's callback: decide and answer the frame.

        Its one zenoh call is ``self.publisher.put`` (``tests/test_protocol_publishing``
        holds it to that).
        """
        decoded = self._decoder.decode(sample.payload.to_bytes())
        view = decoded.message
        if view is None:
            self.dropped += 1
            log.debug("dropped state: %s", decoded.error)
            return
        with self._lock:
            if view.goal_changed:  # kept in step with the decoder, frames old or new
                self._policy_goal = protocol.policy_goal(view.goal, self.subunit_id)
            if not self._frames.take(view.seq):
                return  # a duplicate, an old frame, or one implausibly far ahead
            eta, pump_on = self.decide(view)
            if self.safe_stopped:
                log.info("state frames are back")
                self.safe_stopped = False
            self.last_seq = view.seq
            self._last_word_at = time.monotonic()
            self.publish(view.seq, eta, pump_on, False)

    def on_world_presence(self, sample: zenoh.Sample) -> None:
        """The world's token came or went: a new world numbers its frames from 0."""
        with self._lock:
            self._frames.restart()
            self.last_seq = -1  # a safe stop answers no frame of the new world
            self.world_gone_since = (
                None if sample.kind == zenoh.SampleKind.PUT else time.monotonic()
            )

    def run(self) -> None:
        """Keep the watchdog until stopped.

        A safe stop goes out after every ``watchdog_s`` of silence from the world.
        """
        while not self._stopping.is_set():
            with self._lock:
                silent_s = time.monotonic() - self._last_word_at
                if silent_s >= self.watchdog_s:
                    if not self.safe_stopped:
                        log.warning("no state for %.1f s: safe stop", self.watchdog_s)
                        self.safe_stopped = True
                    self.publish(max(self.last_seq, 0), 0, False, True)
                    self._last_word_at = time.monotonic()
                    silent_s = 0.0
                gone_since = self.world_gone_since
            if gone_since is not None and (
                time.monotonic() - gone_since >= self.world_gone_s
            ):
                log.error(
                    "the world has been gone for %.0f s: exiting", self.world_gone_s
                )
                self.gave_up = True
                return
            self._stopping.wait(self.watchdog_s - silent_s)

    def stop(self) -> None:
        """Make ``run`` return (from any thread; ``on_stop_signals`` calls it)."""
        self._stopping.set()

    def decide(self, view: protocol.SubunitView) -> tuple[int, bool]:
        """η and pump for this frame, under the goal it carries."""
        if self._policy_goal is None:
            return 0, False  # no goal (yet, or none for this subunit): lift, pump off
        eta = decide(
            self.subunit_id,
            view.position_m,
            view.heading_rad,
            view.time_s,
            self._policy_goal,
            view.centre_m,
        )
        return eta, self._policy_goal.jam

    def close(self) -> None:
        """Undeclare this agent's subscribers."""
        for subscriber in self._subscribers:
            subscriber.undeclare()


def claim(
    session: zenoh.Session,
    keys: protocol.Keys,
    subunit_id: int,
    give_up_after_s: float = WORLD_GONE_S,
) -> str | None:
    """Ask the world for ``subunit_id``; "" once granted, else why not.

    The world decides one claim at a time, so of agents started at once for one
    subunit exactly one is granted it. Waits for a world to answer, saying so, and
    returns None if none has after ``give_up_after_s``.
    """
    request = protocol.encode(
        protocol.ClaimMessage(subunit_id, str(session.info.zid()))
    )
    started = time.monotonic()
    refused_since: float | None = None
    next_notice = started + CLAIM_NOTICE_S
    while True:
        for reply in session.get(keys.claim(subunit_id), payload=request, timeout=1.0):
            if reply.ok is None:
                continue
            answer = protocol.decode_claim_reply(reply.ok.payload.to_bytes()).message
            if answer is None:
                continue
            if answer.granted:
                return ""
            now = time.monotonic()
            refused_since = refused_since or now
            if now - refused_since >= CLAIM_PATIENCE_S:
                return answer.detail
            break
        else:
            if time.monotonic() - started >= give_up_after_s:
                return None
            if time.monotonic() >= next_notice:
                log.warning(
                    "no world has granted subunit %d yet (%.0f s); waiting",
                    subunit_id,
                    time.monotonic() - started,
                )
                next_notice += CLAIM_NOTICE_S
        # No answer (no world yet), or refused (a predecessor may be leaving): ask
        # again shortly.
        time.sleep(0.1)


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of ``bcsr agent``."""
    parser = argparse.ArgumentParser(
        prog="bcsr agent",
        description="Run one subunit's controller as its own process. It decides its "
        "η from its own pose and the coordinator's goal, and stops safely "
        "when it loses the world.",
    )
    parser.add_argument(
        "--id", type=int, required=True, metavar="I", help="this subunit's id, 0..N-1"
    )
    parser.add_argument(
        "--watchdog",
        type=float,
        default=WATCHDOG_S,
        metavar="S",
        help="seconds without state before a safe stop (default: %(default)s)",
    )
    parser.add_argument(
        "--world-gone",
        type=float,
        default=WORLD_GONE_S,
        metavar="S",
        help="seconds the world may be gone, or not yet there, before this agent "
        "exits with code 3 (default: %(default)s)",
    )
    add_process_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bcsr agent`` with ``argv``; return the process exit status."""
    parser = build_parser()
    arguments = parser.parse_args(argv)
    configure_logging(arguments, f"agent {arguments.id}")
    if arguments.id < 0 or arguments.id >= protocol.MAX_SUBUNITS:
        parser.error(f"--id must be within 0..{protocol.MAX_SUBUNITS - 1}")
    for flag, seconds in (
        ("--watchdog", arguments.watchdog),
        ("--world-gone", arguments.world_gone),
    ):
        if not 0 < seconds < math.inf:
            parser.error(f"{flag} must be a positive number of seconds, got {seconds}")
    try:
        keys = protocol.Keys(arguments.robot)
        options = bus_options(arguments)
        session = open_session(
            options,
            on_retry=waiting_notice(log, options),
        )
    except ValueError as error:
        parser.error(str(error))
    with session:
        token_key = keys.alive_agent(arguments.id)
        refusal = claim(session, keys, arguments.id, arguments.world_gone)
        if refusal is None:
            print(
                f"bcsr agent: subunit {arguments.id}: no world of robot "
                f"{arguments.robot!r} answered for {arguments.world_gone:g} s; exiting",
                file=sys.stderr,
            )
            return 3
        if refusal:
            print(
                f"bcsr agent: error: robot {arguments.robot!r}: {refusal}",
                file=sys.stderr,
            )
            return 2
        # Subscribe before announcing ourselves, so the first frame after the world
        # sees our token reaches us.
        agent = Agent(
            session, keys, arguments.id, arguments.watchdog, arguments.world_gone
        )

        # Before the token: whoever sees it may stop us at once, and must find us
        # ready to stop cleanly.
        on_stop_signals(agent.stop)
        token = session.liveliness().declare_token(token_key)
        log.info("joined robot %s as subunit %d", arguments.robot, arguments.id)
        try:
            agent.run()
        finally:
            agent.close()
            token.undeclare()
    if agent.gave_up:
        print(
            f"bcsr agent: subunit {arguments.id}: the world has been gone for "
            f"{arguments.world_gone:g} s; exiting",
            file=sys.stderr,
        )
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())

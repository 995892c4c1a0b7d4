"""Where the agent and the coordinator publish (docs/protocol.md).

zenoh-python warns that a zenoh call made inside a callback may deadlock. The
coordinator publishes from its loop only; the agent's state callback is the measured
exception, and may make one zenoh call: a put on the publisher it declared first, with
the default congestion control. These tests stand in for zenoh with a session that
records every call and the thread it came from, and call subscriber callbacks from a
thread of their own, as zenoh does.
"""

import threading
import time
from types import SimpleNamespace

import zenoh

from bcsr.agents import protocol
from bcsr.agents.agent_process import Agent
from bcsr.agents.policy import TrackingGoal
from bcsr.world.coordinator.process import Coordinator

KEYS = protocol.Keys("test")


class Declared:
    def __init__(self, session: "Session", key: str) -> None:
        self.session, self.key = session, key

    def put(self, payload: bytes) -> None:
        self.session.record("put", self.key, payload)

    def undeclare(self) -> None:
        self.session.record("undeclare", self.key)


class Session:
    """What the agent and the coordinator call of a zenoh session, recorded."""

    def __init__(self) -> None:
        self.condition = threading.Condition()
        self.calls: list[tuple[str, str, object, threading.Thread]] = []
        self.callbacks: dict[str, object] = {}

    def record(self, call: str, key: str, detail: object = None) -> None:
        with self.condition:
            self.calls.append((call, key, detail, threading.current_thread()))
            self.condition.notify_all()

    def declare_publisher(self, key: str, **options: object) -> Declared:
        self.record("declare_publisher", key, options)
        return Declared(self, key)

    def declare_subscriber(self, key: str, callback, **options: object) -> Declared:
        self.record("declare_subscriber", key, options)
        self.callbacks[key] = callback
        return Declared(self, key)

    def liveliness(self) -> "Session":
        return self

    def declare_token(self, key: str) -> Declared:
        self.record("declare_token", key)
        return Declared(self, key)

    def deliver(self, key: str, payload: bytes) -> threading.Thread:
        """Call the subscriber's callback as zenoh does: from a thread of its own."""
        sample = SimpleNamespace(
            key_expr=key, payload=SimpleNamespace(to_bytes=lambda: payload), kind=None
        )
        thread = threading.Thread(target=self.callbacks[key], args=(sample,))
        thread.start()
        thread.join()
        return thread

    def puts(self, count: int, timeout_s: float = 10.0) -> list:
        """The first ``count`` puts, once there are as many."""
        with self.condition:
            found = lambda: [c for c in self.calls if c[0] == "put"]  # noqa: E731
            assert self.condition.wait_for(lambda: len(found()) >= count, timeout_s)
            return found()


def in_the_background(run) -> threading.Thread:
    thread = threading.Thread(target=run, name="loop", daemon=True)
    thread.start()
    return thread


def state(seq: int, goal: protocol.GoalMessage | None = None) -> bytes:
    poses = [1.0, 0.0], [0.0, 1.0], [0.0, 1.5]
    return protocol.encode(protocol.StateFrame(seq, 0.1 * seq, *poses, goal=goal))


def test_the_agents_callback_only_puts_on_the_publisher_it_declared_first() -> None:
    session = Session()
    agent = Agent(session, KEYS, subunit_id=0, watchdog_s=60.0)  # type: ignore[arg-type]
    declared = [(call, key) for call, key, _, _ in session.calls]
    assert declared == [
        ("declare_publisher", KEYS.command(0)),
        ("declare_subscriber", KEYS.state),
        ("declare_subscriber", KEYS.alive_world),  # liveliness: a new world's frames
    ]
    options = session.calls[0][2]
    assert options.get("congestion_control", zenoh.CongestionControl.DROP) == (
        zenoh.CongestionControl.DROP
    )
    goal = protocol.GoalMessage(0, 0, "track", target_m=(5.0, 0.0))
    callbacks = [session.deliver(KEYS.state, state(seq, goal)) for seq in range(3)]
    # From the callbacks' threads: one put each, on the command key, and nothing else.
    made = [
        (call, key) for call, key, _, thread in session.calls if thread in callbacks
    ]
    assert made == [("put", KEYS.command(0))] * 3
    commands = [protocol.decode_command(p, 2).message for _, _, p, _ in session.puts(3)]
    assert [command.state_seq for command in commands] == [0, 1, 2]
    assert agent.dropped == 0


def test_the_agents_watchdog_stops_it_safely_from_its_main_loop() -> None:
    session = Session()
    agent = Agent(session, KEYS, subunit_id=1, watchdog_s=0.05)  # type: ignore[arg-type]
    loop = in_the_background(agent.run)
    try:
        puts = session.puts(2)
    finally:
        agent.stop()
        loop.join(5)
    assert not loop.is_alive()
    commands = [protocol.decode_command(p, 2).message for _, _, p, _ in puts]
    assert all(command.safe_stop and command.eta == 0 for command in commands)
    assert all(thread is loop for _, _, _, thread in puts)


class Task:
    """A task that ends at its third frame."""

    name = "stub"

    def start(self, state: object) -> None:
        self.updates = 0

    def update(self, state: object) -> SimpleNamespace:
        self.updates += 1
        goal = TrackingGoal(target_m=(5.0, 0.0), lifters="align")
        return SimpleNamespace(goal=goal, done=self.updates == 3)

    def summary(self, state: object) -> dict:
        return {"updates": self.updates}


def test_the_coordinator_publishes_goals_and_outcome_from_its_loop_only() -> None:
    session = Session()
    coordinator = Coordinator(session, KEYS, Task(), max_time_s=60.0)  # type: ignore[arg-type]
    summaries: list = []
    loop = in_the_background(lambda: summaries.append(coordinator.run()))
    try:
        callbacks = [session.deliver(KEYS.state, state(seq)) for seq in range(3)]
        puts = session.puts(4)  # three goals and the outcome
        time.sleep(0.05)
    finally:
        coordinator.stop()
        loop.join(5)
    assert not loop.is_alive()
    assert not [call for call in session.calls if call[3] in callbacks]
    assert all(thread is loop for _, _, _, thread in puts)
    goals = [protocol.decode_goal(p).message for _, k, p, _ in puts if k == KEYS.goal]
    assert [(goal.state_seq, goal.done) for goal in goals] == [
        (0, False),
        (1, False),
        (2, True),
    ]
    (outcome,) = [p for _, key, p, _ in puts if key == KEYS.outcome]
    assert protocol.decode_outcome(outcome).message.summary["updates"] == 3
    assert summaries == [{"updates": 3, **summaries[0]}]

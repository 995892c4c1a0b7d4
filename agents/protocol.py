"""The bcsr wire protocol: zenoh key expressions and msgpack messages.

Every process imports this module and nothing else to speak to the others, so a
hardware bridge can stand in for the world process by speaking it. ``docs/protocol.md``
describes the same in prose.

Each message is a frozen dataclass whose fields are declared once, with ``wire``: the
field's key on the wire and the ``Check`` that reads it back (``bcsr.agents.wire``, the
codec, re-exported here). One generic ``encode`` writes every message and one generic
``decode`` reads every message. Decoding never raises on bad input: it returns a
``DecodeResult`` with no message and says why, so a receiver can drop the message and
count it.

Keys, all under ``bcsr/<robot>/`` so several robots share one bus:

| key | publisher | message |
| --- | --- | --- |
| ``world/state`` | world (or bridge) | ``StateFrame`` every control tick |
| ``coordinator/goal`` | coordinator | ``GoalMessage`` |
| ``agent/<id>/command`` | agent ``id`` | ``CommandMessage`` |
| ``world/event`` | world | ``EventMessage`` (failures, rejoins, drops) |
| ``coordinator/outcome`` | coordinator | ``OutcomeMessage`` when the task ends |
| ``world/reset`` | PettingZoo env | ``ResetMessage`` (worlds with ``--serve``) |
| ``tracker/poses`` | external tracker | ``TrackerPosesMessage`` (to a bridge) |
| ``launch/resume`` | ``bcsr launch`` | ``ResumeMessage`` (to a world held for faults) |
| ``alive/world`` | world | liveliness token |
| ``alive/coordinator`` | coordinator | liveliness token |
| ``alive/agent/<id>`` | agent ``id`` | liveliness token |
| ``agent/<id>/claim`` | world (queryable) | ``ClaimMessage`` in, ``ClaimReply`` out |
"""

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import msgpack

from bcsr.agents.alignment import LIFTER_BEHAVIOURS
from bcsr.agents.policy import Goal, ShapeGoal, TrackingGoal
from bcsr.agents.tracking import TRACKING_COSTS
from bcsr.agents.wire import (  # noqa: F401 - also this module's public names
    MAX_BYTES,
    MAX_SUBUNITS,
    MAX_TAG_ID,
    PROTOCOL_VERSION,
    SEED_MAX,
    SEQUENCE_MAX,
    Check,
    DecodeResult,
    Malformed,
    Message,
    checked_integer,
    choice,
    decode,
    encode,
    fields_of,
    flag,
    frozen_instance,
    integer,
    known_subunit,
    known_subunits,
    mapping,
    nested,
    nil_or,
    per_subunit,
    point,
    points,
    read_message,
    real,
    reals,
    short_name,
    tag_ids,
    text,
    text_or_empty,
    unpack_envelope,
    wire,
)

TASKS = ("track", "shape")
COSTS = TRACKING_COSTS

_ROBOT_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def check_robot_name(robot: str) -> str:
    """A robot name usable as one key-expression chunk: letters, digits, _ and -."""
    if not _ROBOT_NAME.match(robot):
        raise ValueError(
            f"robot name {robot!r} must be 1-64 letters, digits, '_' or '-'"
        )
    return robot


@dataclass(frozen=True)
class Keys:
    """The key expressions of one robot."""

    robot: str = "robot"

    def __post_init__(self) -> None:
        check_robot_name(self.robot)

    @property
    def prefix(self) -> str:
        """Every key of this robot starts with this."""
        return f"bcsr/{self.robot}"

    @property
    def state(self) -> str:
        """World state frames."""
        return f"{self.prefix}/world/state"

    @property
    def event(self) -> str:
        """World events: failures detected, subunits rejoining, messages dropped."""
        return f"{self.prefix}/world/event"

    @property
    def reset(self) -> str:
        """Requests to start a new episode (a world started with ``--serve``)."""
        return f"{self.prefix}/world/reset"

    @property
    def goal(self) -> str:
        """The coordinator's broadcast goal."""
        return f"{self.prefix}/coordinator/goal"

    @property
    def outcome(self) -> str:
        """The coordinator's report when the task ends."""
        return f"{self.prefix}/coordinator/outcome"

    def command(self, subunit_id: int) -> str:
        """Commands of one agent."""
        return f"{self.prefix}/agent/{subunit_id}/command"

    @property
    def all_commands(self) -> str:
        """Commands of every agent (for the world's subscriber)."""
        return f"{self.prefix}/agent/*/command"

    def claim(self, subunit_id: int) -> str:
        """Where agent ``subunit_id`` asks the world for its id (a query)."""
        return f"{self.prefix}/agent/{subunit_id}/claim"

    @property
    def all_claims(self) -> str:
        """Every agent's claim key (for the world's queryable)."""
        return f"{self.prefix}/agent/*/claim"

    def alive_agent(self, subunit_id: int) -> str:
        """Liveliness token of one agent."""
        return f"{self.prefix}/alive/agent/{subunit_id}"

    @property
    def alive_agents(self) -> str:
        """Liveliness tokens of every agent."""
        return f"{self.prefix}/alive/agent/*"

    @property
    def alive_world(self) -> str:
        """Liveliness token of the world (or the hardware bridge)."""
        return f"{self.prefix}/alive/world"

    @property
    def tracker_poses(self) -> str:
        """Tag poses from an external tracker (``bcsr bridge`` with a bus tracker)."""
        return f"{self.prefix}/tracker/poses"

    @property
    def resume(self) -> str:
        """The launcher's word that a held lockstep world may go on."""
        return f"{self.prefix}/launch/resume"

    @property
    def alive_coordinator(self) -> str:
        """Liveliness token of the coordinator."""
        return f"{self.prefix}/alive/coordinator"

    def agent_id_of(self, key: str) -> int | None:
        """The subunit id in an ``alive/agent/<id>`` or ``agent/<id>/command`` key."""
        match = re.match(
            rf"^{re.escape(self.prefix)}/(?:alive/)?agent/(\d{{1,6}})(?:/|$)", str(key)
        )
        return int(match.group(1)) if match else None


@dataclass(frozen=True)
class GoalMessage(Message, kind="goal"):
    """The coordinator's broadcast: what every subunit's law needs besides its pose.

    ``state_seq`` is the state frame the goal was computed from; subunits act on it
    from the next tick on. Tracking: ``target_m`` (each subunit turns it into α with the
    frame's centre), ``lifters`` what lifters do (Algorithm 1's mode), ``cost`` the role
    rule. Shapes: ``desired_m`` lists every subunit's desired (x, y). ``jam`` switches
    every pump. ``done`` says the task has ended.
    """

    seq: int = wire("seq", integer())
    state_seq: int = wire("state_seq", integer())
    task: str = wire("task", choice(TASKS))
    jam: bool = wire("jam", flag(), default=False)
    lifters: str = wire("lifters", choice(LIFTER_BEHAVIOURS), default="vibrate")
    cost: str = wire("cost", choice(COSTS), default="linearised")
    target_m: tuple[float, float] | None = wire("target", nil_or(point()), default=None)
    desired_m: list[tuple[float, float]] | None = wire(
        "desired", nil_or(points()), default=None
    )
    done: bool = wire("done", flag(), default=False)

    def cross_check(self) -> None:
        """Each task carries what its law needs."""
        if self.task == "shape" and self.desired_m is None:
            raise Malformed("a shape goal needs desired positions")
        if self.task == "track" and self.target_m is None:
            raise Malformed("a tracking goal needs a target")


def goal_message(seq: int, state_seq: int, goal: Goal, done: bool) -> GoalMessage:
    """The wire form of a task's goal, computed from state frame ``state_seq``."""
    if isinstance(goal, TrackingGoal):
        return GoalMessage(
            seq=seq,
            state_seq=state_seq,
            task="track",
            jam=goal.jam,
            lifters=goal.lifters,
            cost=goal.cost,
            target_m=goal.target_m,
            done=done,
        )
    return GoalMessage(
        seq=seq,
        state_seq=state_seq,
        task="shape",
        jam=goal.jam,
        # Rows may be a numpy array's (the coordinator's): plain floats for msgpack.
        desired_m=[(float(x), float(y)) for x, y in goal.desired_positions_m],
        done=done,
    )


def policy_goal(goal: GoalMessage | None, subunit_id: int) -> Goal | None:
    """The control laws' view of a goal message; None if it gives this subunit none."""
    if goal is None:
        return None
    if goal.task == "shape":
        if goal.desired_m is None or len(goal.desired_m) <= subunit_id:
            return None
        return ShapeGoal(desired_positions_m=goal.desired_m, jam=goal.jam)
    assert goal.target_m is not None  # decoding refuses a tracking goal without one
    return TrackingGoal(
        target_m=goal.target_m,
        lifters=goal.lifters,  # type: ignore[arg-type]
        jam=goal.jam,
        cost=goal.cost,  # type: ignore[arg-type]
    )


@dataclass(frozen=True)
class StateFrame(Message, kind="state"):
    """What the world (or the tracker of the real robot) sees, every control tick.

    Units: metres, radians, seconds. ``seq`` counts ticks from 0; ``centre_m`` is the
    robot's centre of geometry (the subunits' mean position, as the tracker reports it);
    ``jam`` is the jam level 0..1; ``failed`` lists failed subunit ids; ``dropped``
    counts the malformed messages the world has dropped so far; ``lockstep`` says the
    world waits for every agent's answer before the next tick. ``goal`` is the
    coordinator's latest goal, relayed by the world: the one every subunit acts on this
    tick (in lockstep, the goal computed from the previous frame; none at frame 0).
    ``episode`` is the ``ResetMessage`` that started this episode (0 without one).

    A hardware bridge's frames say what a tracker knows and a simulation does not:
    ``wall_time_s`` stamps the poses (``time.time()``), ``pose_age_s`` is how old each
    subunit's pose is (a tag unseen keeps its last pose, and ages), and
    ``jam_estimated`` says ``jam`` is estimated from the commanded pumps rather than
    measured. A simulated world leaves them out.
    """

    seq: int = wire("seq", integer())
    time_s: float = wire("t", real())
    x_m: list[float] = wire("x", per_subunit())
    y_m: list[float] = wire("y", per_subunit())
    heading_rad: list[float] = wire("th", per_subunit())
    centre_m: tuple[float, float] = wire("centre", point(), default=(0.0, 0.0))
    goal: GoalMessage | None = wire("goal", nil_or(nested(GoalMessage)), default=None)
    failed: list[int] = wire("failed", known_subunits(), default_factory=list)
    jam_level: float = wire("jam", real(0.0, 1.0), default=0.0)
    dropped: int = wire("dropped", integer(), default=0)
    lockstep: bool = wire("lockstep", flag(), default=False)
    episode: int = wire("episode", integer(), optional=True, default=0)
    wall_time_s: float | None = wire(
        "wall", nil_or(real(0.0)), optional=True, default=None
    )
    pose_age_s: list[float] | None = wire(
        "age", nil_or(per_subunit()), optional=True, default=None
    )
    jam_estimated: bool = wire("jam_est", flag(), optional=True, default=False)

    @property
    def subunit_count(self) -> int:
        """N."""
        return len(self.x_m)


FRAME_WINDOW = 256
"""How far past the last frame taken a receiver takes the next. A world publishes one
frame per tick, so a genuine jump is a few frames lost on the way; taking any jump would
let one forged frame with a huge number silence every genuine frame after it."""

RESYNC_FRAMES = 3
"""Consecutive frames outside the window that move a receiver onto them: a receiver
that stalled for longer than the window follows its world again after three frames,
and one forged frame never moves it."""


class SequenceWindow:
    """Which frame numbers a receiver takes from its world: a bounded window.

    A frame is taken if its ``seq`` comes after the last one taken, by at most
    ``ahead``. Any other frame (old, repeated, or too far ahead) is refused, unless it
    and the ``resync_after - 1`` frames just before it run on one by one: then the
    sender has really moved (a receiver that stalled, a world that restarted unseen),
    and the window follows it. ``restart`` starts over, whatever the next frame's
    number: for when the receiver sees its world's session end (its liveliness token
    went, or a new one came), which a forged message cannot fake on a secure bus.
    """

    def __init__(self, ahead: int = FRAME_WINDOW, resync_after: int = RESYNC_FRAMES):
        self.ahead = ahead
        self.resync_after = resync_after
        self.last: int | None = None
        self.refused = 0
        self._outside: int | None = None  # the last refused frame's seq
        self._outside_run = 0  # how many refused frames ran on one by one to it

    def take(self, seq: int) -> bool:
        """Whether to take frame ``seq`` (and if so, it is the last one taken)."""
        if self.last is None or self.last < seq <= self.last + self.ahead:
            self.last, self._outside, self._outside_run = seq, None, 0
            return True
        running_on = self._outside is not None and seq == self._outside + 1
        self._outside_run = self._outside_run + 1 if running_on else 1
        self._outside = seq
        if self._outside_run >= self.resync_after:
            self.last, self._outside, self._outside_run = seq, None, 0
            return True
        self.refused += 1
        return False

    def restart(self) -> None:
        """The sender's session ended or began: take its next frame, whatever it is."""
        self.last, self._outside, self._outside_run = None, None, 0


@dataclass(frozen=True)
class CommandMessage(Message, kind="command", max_bytes=4096):
    """One agent's command: its wheg's η and its pump, answering one state frame.

    ``safe_stop``: the agent has lost the world (no state within its watchdog) and asks
    for no drive, no vibration and no pump; ``eta`` is then 0.
    """

    subunit_id: int = wire("id", known_subunit())
    seq: int = wire("seq", integer())
    state_seq: int = wire("state_seq", integer())
    eta: int = wire("eta", integer(-1, 1))
    pump_on: bool = wire("pump", flag())
    safe_stop: bool = wire("stop", flag(), default=False)


@dataclass(frozen=True)
class EventMessage(Message, kind="event"):
    """Something the world noticed. ``wall_time_s`` is ``time.time()`` at detection.

    Kinds: ``failed`` (a subunit's agent left, or never joined), ``rejoined``,
    ``coordinator_lost`` (its liveliness token went: the world relays no goal, and
    every subunit holds still), ``coordinator_joined`` (a coordinator is back),
    ``started`` (the run's first tick), ``stopped``.
    """

    kind: str = wire("event", text())
    subunit_id: int | None = wire("id", nil_or(integer(0, MAX_SUBUNITS - 1)))
    time_s: float = wire("t", real())
    wall_time_s: float = wire("wall", real())
    # Only for people reading logs: a detail that is not text is not worth a drop.
    detail: str = wire("detail", text_or_empty(), optional=True, default="")


@dataclass(frozen=True)
class OutcomeMessage(Message, kind="outcome"):
    """The coordinator's report at the end of a task (the run's JSON summary)."""

    summary: dict[str, Any] = wire("summary", mapping())


@dataclass(frozen=True)
class ResetMessage(Message, kind="reset", max_bytes=65536):
    """A request to a world serving episodes (``bcsr world --serve``) to start one.

    ``seq`` names the episode (its frames carry it as ``episode``; choose one not used
    before, and > 0). The world rebuilds its robot at the initial rotation of ``seed``
    (as ``bcsr sim --seed``), or at ``rotation_deg`` degrees if given (as ``bcsr sim
    --rotation``), with the ``failed`` subunits failed and every other one live, in
    ``arena`` (with a corridor's ``corridor_width_m``) from the ``start``
    configuration (jammed if ``start_jammed``), with the ``robot_params`` that differ
    from the defaults (the world checks them), and ends the episode after ``max_ticks``
    ticks, when a goal says done, or when the next reset comes. ``subunits`` is the
    robot size the sender expects (0: not said); a world of another size refuses it. A
    world that cannot do what a reset asks drops it, counts it and says why in its log.
    """

    seq: int = wire("seq", integer(1, SEQUENCE_MAX))
    seed: int = wire("seed", integer(0, SEED_MAX))
    max_ticks: int = wire("max_ticks", integer(1, SEQUENCE_MAX))
    failed: list[int] = wire(
        "failed", known_subunits(as_set=True), optional=True, default_factory=list
    )
    arena: str = wire("arena", short_name(), optional=True, default="open")
    corridor_width_m: float = wire(
        "corridor_width_m", real(positive=True), optional=True, default=0.4
    )
    start: str = wire("start", short_name(), optional=True, default="circle")
    start_jammed: bool = wire("start_jammed", flag(), optional=True, default=False)
    robot_params: dict[str, float] = wire(
        "robot_params", mapping(), optional=True, default_factory=dict
    )
    subunits: int = wire("subunits", integer(0, MAX_SUBUNITS), optional=True, default=0)
    rotation_deg: float | None = wire(
        "rotation_deg", nil_or(real()), optional=True, default=None
    )


@dataclass(frozen=True)
class TrackerPosesMessage(Message, kind="poses", max_bytes=65536):
    """Tag poses from an external tracker, on the floor, for a hardware bridge.

    ``tags`` lists the tag ids seen in one camera frame; ``x_m``, ``y_m`` and
    ``heading_rad`` are each tag's pose in the floor frame (metres, radians, the
    reference tag's frame), and ``wall_time_s`` is when the camera frame was taken
    (``time.time()``). A tag not in the list was not seen.
    """

    seq: int = wire("seq", integer())
    wall_time_s: float = wire("wall", real(0.0))
    tags: list[int] = wire("tags", tag_ids())
    x_m: list[float] = wire("x", reals())
    y_m: list[float] = wire("y", reals())
    heading_rad: list[float] = wire("th", reals())

    def cross_check(self) -> None:
        """One pose per tag."""
        if (
            not len(self.tags)
            == len(self.x_m)
            == len(self.y_m)
            == len(self.heading_rad)
        ):
            raise Malformed("tags, x, y and th must have one entry per tag")


@dataclass(frozen=True)
class ResumeMessage(Message, kind="resume"):
    """The launcher's answer to a lockstep world holding frame ``seq`` for faults.

    A world started with ``--hold-at`` holds, before its first frame at or after each
    of those times, until the launcher has applied the faults due then and says
    what it did: the agents it killed (``gone``) and started again (``back``), and
    ``coordinator`` ``"gone"`` or ``"back"`` (or ``""``). The world goes on once it
    sees each of those liveliness changes, so every fault lands on its own tick in
    every run.
    """

    seq: int = wire("seq", integer())
    gone: list[int] = wire("gone", known_subunits(as_set=True), default_factory=list)
    back: list[int] = wire("back", known_subunits(as_set=True), default_factory=list)
    coordinator: str = wire("coordinator", choice(("", "gone", "back")), default="")


@dataclass(frozen=True)
class ClaimMessage(Message, kind="claim"):
    """An agent asking the world for subunit ``subunit_id`` before it announces itself.

    ``session`` is the asking zenoh session's id. The world answers one claim at a
    time, so of two agents started at once for one subunit exactly one is granted it.
    """

    subunit_id: int = wire("id", known_subunit())
    session: str = wire("session", text())


@dataclass(frozen=True)
class ClaimReply(Message, kind="claim_reply"):
    """The world's answer to a ``ClaimMessage``; ``detail`` says why not."""

    granted: bool = wire("granted", flag())
    detail: str = wire("detail", text_or_empty(), default="")


def decode_claim(payload: bytes, subunit_count: int) -> DecodeResult:
    """A ``ClaimMessage`` from bytes, or why it is malformed or out of range."""
    return decode(payload, ClaimMessage, subunit_count=subunit_count)


def decode_claim_reply(payload: bytes) -> DecodeResult:
    """A ``ClaimReply`` from bytes, or the reason it is malformed."""
    return decode(payload, ClaimReply)


def decode_resume(payload: bytes, subunit_count: int) -> DecodeResult:
    """A ``ResumeMessage`` from bytes, or why it is malformed or out of range."""
    return decode(payload, ResumeMessage, subunit_count=subunit_count)


def decode_tracker_poses(payload: bytes) -> DecodeResult:
    """A ``TrackerPosesMessage`` from bytes, or the reason it is malformed."""
    return decode(payload, TrackerPosesMessage)


def decode_state(payload: bytes) -> DecodeResult:
    """A ``StateFrame`` from bytes, or the reason it is malformed."""
    return decode(payload, StateFrame)


def decode_goal(payload: bytes) -> DecodeResult:
    """A ``GoalMessage`` from bytes, or the reason it is malformed."""
    return decode(payload, GoalMessage)


def decode_command(payload: bytes, subunit_count: int) -> DecodeResult:
    """A ``CommandMessage`` from bytes, or why it is malformed or out of range."""
    return decode(payload, CommandMessage, subunit_count=subunit_count)


def decode_event(payload: bytes) -> DecodeResult:
    """An ``EventMessage`` from bytes, or the reason it is malformed."""
    return decode(payload, EventMessage)


def decode_outcome(payload: bytes) -> DecodeResult:
    """An ``OutcomeMessage`` from bytes, or the reason it is malformed."""
    return decode(payload, OutcomeMessage)


def decode_reset(payload: bytes, subunit_count: int) -> DecodeResult:
    """A ``ResetMessage`` from bytes, or why it is malformed or out of range."""
    return decode(payload, ResetMessage, subunit_count=subunit_count)


# --- the agent's hot paths: a frame in and a command out, every tick -----------------


@dataclass(frozen=True)
class SubunitView:
    """The part of a state frame that one subunit's agent acts on.

    ``goal_changed``: the goal's content (all but its sequence numbers) differs from
    the previous frame's, so whatever the agent derived from it must be rebuilt.
    ``goal`` is the goal as first seen with this content: its ``seq`` and
    ``state_seq`` are those of that frame, not of this one.
    """

    seq: int
    time_s: float
    subunit_count: int
    position_m: tuple[float, float]
    heading_rad: float
    centre_m: tuple[float, float]
    goal: GoalMessage | None
    goal_changed: bool


class SubunitViewDecoder:
    """Decodes state frames for one subunit's agent: its hot path, kept as measured.

    It accepts what ``decode(payload, StateFrame, subunit_id=...)`` accepts: every
    field but the other subunits' entries of ``x``, ``y`` and ``th``, which are theirs
    to check. Two things make it faster (``docs/protocol.md`` has the figures): the
    usual frame is accepted in one test, and only a frame failing it goes through the
    codec, which decides and says why; and the goal is read only when its content
    changes (for tracking, a few times per run). ``tests/test_protocol.py`` checks
    that it agrees with the codec on valid, mutated and garbage payloads.
    """

    def __init__(self, subunit_id: int) -> None:
        """A decoder for subunit ``subunit_id``."""
        self.subunit_id = subunit_id
        self._goal_content: bytes | None = None
        self._goal: GoalMessage | None = None

    def decode(self, payload: bytes) -> DecodeResult:
        """A ``SubunitView`` from bytes, or the reason the frame is dropped."""
        try:
            data = unpack_envelope(payload, StateFrame.wire_kind, StateFrame.max_bytes)
            raw_goal = data.get("goal")
            data["goal"] = None  # read below, unless it is the goal already known
            view = self._usual(data)
            if view is None:
                frame = read_message(StateFrame, data, {"subunit_id": self.subunit_id})
                view = self._own_part(frame)
            # Last, so the goal remembered is always that of the last frame returned.
            view["goal"], view["goal_changed"] = self._goal_of(raw_goal)
            return DecodeResult(frozen_instance(SubunitView, view))
        except Malformed as error:
            return DecodeResult(error=str(error))

    def _usual(self, data: dict[str, Any]) -> dict[str, Any] | None:
        """The view of a frame as the world sends it, or None to ask the codec.

        Accepts only what the codec accepts (``StateFrame``'s checks, in one test).
        """
        if not (
            data.get("wall") is None
            and data.get("age") is None
            and data.get("jam_est", False) is False
        ):
            return None  # a bridge's frame: its extra fields are the codec's to check
        i = self.subunit_id
        get: Callable[[str], Any] = data.get
        x, y, th, centre, failed = (
            get(k) for k in ("x", "y", "th", "centre", "failed")
        )
        if not (
            type(x) is list
            and type(y) is list
            and type(th) is list
            and type(centre) is list
            and type(failed) is list
        ):
            return None
        n = len(x)
        if not (
            i < n <= MAX_SUBUNITS
            and len(y) == n
            and len(th) == n
            and len(centre) == 2
            and len(failed) <= n
        ):
            return None
        jam = get("jam")
        reals = (get("t"), x[i], y[i], th[i], centre[0], centre[1], jam)
        # All floats with a finite sum means each is finite (built-in sum: fsum raises
        # on an overflow where sum gives inf).
        if not (all(type(v) is float for v in reals) and math.isfinite(sum(reals))):
            return None
        seq, dropped, episode = get("seq"), get("dropped"), data.get("episode", 0)
        if not (
            0.0 <= jam <= 1.0
            and type(seq) is int
            and type(dropped) is int
            and type(episode) is int
            and 0 <= seq <= SEQUENCE_MAX
            and 0 <= dropped <= SEQUENCE_MAX
            and 0 <= episode <= SEQUENCE_MAX
            and type(get("lockstep")) is bool
            and all(type(f) is int and 0 <= f < n for f in failed)
        ):
            return None
        return {
            "seq": seq,
            "time_s": reals[0],
            "subunit_count": n,
            "position_m": (reals[1], reals[2]),
            "heading_rad": reals[3],
            "centre_m": (reals[4], reals[5]),
        }

    def _own_part(self, frame: StateFrame) -> dict[str, Any]:
        i = self.subunit_id
        return {
            "seq": frame.seq,
            "time_s": frame.time_s,
            "subunit_count": frame.subunit_count,
            "position_m": (frame.x_m[i], frame.y_m[i]),
            "heading_rad": frame.heading_rad[i],
            "centre_m": frame.centre_m,
        }

    def _goal_of(self, raw: Any) -> tuple[GoalMessage | None, bool]:
        if raw is None:
            changed = self._goal is not None
            self._goal_content, self._goal = None, None
            return None, changed
        content = None
        if isinstance(raw, dict):
            # The goal's bytes with its sequence numbers zeroed: equal bytes, equal
            # content (unlike ==, bytes tell True from 1 and 1 from 1.0).
            numbers = raw.get("seq"), raw.get("state_seq")
            raw["seq"] = raw["state_seq"] = 0
            content = msgpack.packb(raw)
            raw["seq"], raw["state_seq"] = numbers
            if content == self._goal_content:
                checked_integer(numbers[0], "seq", 0, SEQUENCE_MAX)
                checked_integer(numbers[1], "state_seq", 0, SEQUENCE_MAX)
                return self._goal, False
        goal = nested(GoalMessage).read(raw, "goal", {})
        self._goal_content, self._goal = content, goal
        return goal, True


class CommandEncoder:
    """Encodes one agent's commands in one reused map: its hot path, kept as measured.

    The same bytes as ``encode(CommandMessage(subunit_id, ...))`` (every command field
    is written as it is), without building a message and its map every tick.
    """

    def __init__(self, subunit_id: int) -> None:
        """An encoder for subunit ``subunit_id``'s commands."""
        self._wire = CommandMessage(subunit_id, 0, 0, 0, False).to_wire()
        # The keys of the fields after the id, in order: seq, state_seq, eta, ...
        self._keys = tuple(entry.key for entry in fields_of(CommandMessage)[1:])
        self._pack = msgpack.Packer(use_bin_type=True).pack

    def encode(
        self, seq: int, state_seq: int, eta: int, pump_on: bool, safe_stop: bool
    ) -> bytes:
        """The bytes of ``CommandMessage(subunit_id, seq, state_seq, eta, ...)``."""
        wire, (seq_key, state_seq_key, eta_key, pump_key, stop_key) = (
            self._wire,
            self._keys,
        )
        wire[seq_key], wire[state_seq_key], wire[eta_key] = seq, state_seq, eta
        wire[pump_key], wire[stop_key] = pump_on, safe_stop
        return self._pack(wire)

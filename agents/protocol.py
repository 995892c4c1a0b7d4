"""The bcsr wire protocol: zenoh key expressions and msgpack messages.

Every process imports this module and nothing else to speak to the others, so a
hardware bridge can stand in for the world process by speaking it. ``docs/protocol.md``
describes the same in prose.

Each message is a frozen dataclass whose fields are declared once, with ``wire``: the
field's key on the wire and the ``Check`` that reads it back. One generic ``encode``
writes every message and one generic ``decode`` reads every message. Decoding never
raises on bad input: it returns a ``DecodeResult`` with no message and says why, so a
receiver can drop the message and count it.

Keys, all under ``bcsr/<robot>/`` so several robots share one bus:

| key | publisher | message |
| --- | --- | --- |
| ``world/state`` | world (or bridge) | ``StateFrame`` every control tick |
| ``coordinator/goal`` | coordinator | ``GoalMessage`` |
| ``agent/<id>/command`` | agent ``id`` | ``CommandMessage`` |
| ``world/event`` | world | ``EventMessage`` (failures, rejoins, drops) |
| ``coordinator/outcome`` | coordinator | ``OutcomeMessage`` when the task ends |
| ``world/reset`` | PettingZoo env | ``ResetMessage`` (worlds with ``--serve``) |
| ``alive/world`` | world | liveliness token |
| ``alive/coordinator`` | coordinator | liveliness token |
| ``alive/agent/<id>`` | agent ``id`` | liveliness token |
"""

import math
import re
from collections.abc import Callable
from dataclasses import MISSING, Field, dataclass, field, fields
from typing import Any, ClassVar, NamedTuple, TypeVar

import msgpack

from bcsr.agents.alignment import LIFTER_BEHAVIOURS
from bcsr.agents.policy import Goal, ShapeGoal, TrackingGoal
from bcsr.agents.tracking import TRACKING_COSTS

PROTOCOL_VERSION = 2
"""Bumped whenever a message's fields change meaning; receivers drop other versions."""

MAX_SUBUNITS = 1024
"""Largest robot a message may describe: bounds every array a receiver accepts."""

SEQUENCE_MAX = 2**62
"""Largest sequence number a message may carry: within msgpack's integers with room to
spare, and never reached by a counter ticking for centuries."""

SEED_MAX = SEQUENCE_MAX
"""Largest seed a reset may carry: the seed bound for every module to import."""

MAX_BYTES = 1 << 20
"""Largest payload of the message kinds that name no smaller limit."""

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
    def alive_coordinator(self) -> str:
        """Liveliness token of the coordinator."""
        return f"{self.prefix}/alive/coordinator"

    def agent_id_of(self, key: str) -> int | None:
        """The subunit id in an ``alive/agent/<id>`` or ``agent/<id>/command`` key."""
        match = re.match(
            rf"^{re.escape(self.prefix)}/(?:alive/)?agent/(\d{{1,6}})(?:/|$)", str(key)
        )
        return int(match.group(1)) if match else None


# --- checks: how one field is read from the wire, and written to it ------------------


class Malformed(ValueError):
    """Raised by a check; ``decode`` turns it into a ``DecodeResult`` saying why."""


def _as_is(value: Any) -> Any:
    return value


class Check(NamedTuple):
    """How one field is read from the wire, checked, and written back.

    ``read(value, key, context)`` gets the unpacked value (None if the key is missing),
    the key (to say what is wrong) and the decoding's context: what the receiver said
    (``subunit_count``, ``subunit_id``) and what earlier fields set. It returns the
    field's value or raises ``Malformed``. ``write(value)`` is what goes on the wire.
    """

    read: Callable[[Any, str, dict[str, Any]], Any]
    write: Callable[[Any], Any] = _as_is


def _integer(value: Any, key: str, low: int, high: int) -> int:
    # msgpack unpacks exact ints and bools: ``type is int`` refuses bools too.
    if type(value) is not int or not low <= value <= high:
        raise Malformed(f"{key} must be an integer in [{low}, {high}], got {value!r}")
    return value


def _real(value: Any, key: str) -> float:
    if type(value) is not float:
        if type(value) is not int:
            raise Malformed(f"{key} must be a number, got {type(value).__name__}")
        value = float(value)
    if not math.isfinite(value):
        raise Malformed(f"{key} must be finite, got {value}")
    return value


def _point(value: Any, key: str) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise Malformed(f"{key} must be [x, y]")
    return (_real(value[0], key), _real(value[1], key))


def integer(low: int = 0, high: int = SEQUENCE_MAX) -> Check:
    """An integer in [low, high]: by default a sequence number."""
    return Check(lambda value, key, context: _integer(value, key, low, high))


def known_subunit() -> Check:
    """A subunit id: an integer below the context's ``subunit_count``."""
    return Check(
        lambda value, key, context: _integer(
            value, key, 0, context["subunit_count"] - 1
        )
    )


def known_subunits(as_set: bool = False) -> Check:
    """Subunit ids, no more than there are subunits; ``as_set``: sorted, once each."""

    def read(value: Any, key: str, context: dict[str, Any]) -> list[int]:
        count = context["subunit_count"]
        if not isinstance(value, list) or len(value) > count:
            raise Malformed(f"{key} must be a list of subunit ids")
        ids = [_integer(i, key, 0, count - 1) for i in value]
        return sorted(set(ids)) if as_set else ids

    return Check(read)


def real(
    low: float = -math.inf, high: float = math.inf, positive: bool = False
) -> Check:
    """A finite number in [low, high]; ``positive``: above 0 as well."""

    def read(value: Any, key: str, context: dict[str, Any]) -> float:
        value = _real(value, key)
        if not low <= value <= high:
            raise Malformed(f"{key} must be within [{low}, {high}], got {value}")
        if positive and value <= 0.0:
            raise Malformed(f"{key} must be positive, got {value}")
        return value

    return Check(read)


def per_subunit() -> Check:
    """One finite number per subunit, 1..MAX_SUBUNITS of them.

    The first such field of a message sets the context's ``subunit_count``, and the
    others must have as many entries. With a ``subunit_id`` in the context (an agent
    reading a frame) only that subunit's entry is checked: the other entries are what
    the other subunits act on, and their own agents check them.
    """

    def read(value: Any, key: str, context: dict[str, Any]) -> list[float]:
        if not isinstance(value, list) or not 0 < len(value) <= MAX_SUBUNITS:
            raise Malformed(f"{key} must be a list of 1..{MAX_SUBUNITS} numbers")
        count = context.setdefault("subunit_count", len(value))
        if len(value) != count:
            raise Malformed(f"{key} has {len(value)} entries, expected {count}")
        own = context.get("subunit_id")
        if own is not None:
            if own >= count:
                raise Malformed(f"subunit {own} is not in a frame of {count}")
            value[own] = _real(value[own], key)
            return value
        # All floats with a finite sum means every entry is finite (a NaN or an
        # infinity makes the sum non-finite): one pass in C for the usual frame.
        if all(type(v) is float for v in value) and math.isfinite(sum(value)):
            return value
        return [_real(v, key) for v in value]

    return Check(read)


def _kept_if(test: Callable[[Any], bool], must_be: str) -> Check:
    """A check that keeps a value passing ``test``; the error says what it must be."""

    def read(value: Any, key: str, context: dict[str, Any]) -> Any:
        if not test(value):
            raise Malformed(f"{key} must be {must_be}, got {value!r:.60}")
        return value

    return Check(read)


def flag() -> Check:
    """True or false."""
    return _kept_if(lambda value: type(value) is bool, "true or false")


def choice(choices: tuple[str, ...]) -> Check:
    """One of a few strings."""
    return _kept_if(
        lambda value: type(value) is str and value in choices, f"one of {choices}"
    )


def text() -> Check:
    """A string."""
    return _kept_if(lambda value: type(value) is str, "a string")


def text_or_empty() -> Check:
    """A string; anything else reads as "" (for text that only people read)."""
    return Check(lambda value, key, context: value if type(value) is str else "")


def short_name() -> Check:
    """A short lowercase name (the receiver checks that it means something)."""
    return _kept_if(
        lambda value: (
            type(value) is str and re.fullmatch("[a-z_]{1,32}", value) is not None
        ),
        "a short lowercase name",
    )


def point() -> Check:
    """An (x, y) pair of finite numbers, [x, y] on the wire."""
    return Check(lambda value, key, context: _point(value, key), list)


def points() -> Check:
    """1..MAX_SUBUNITS (x, y) pairs."""

    def read(value: Any, key: str, context: dict[str, Any]) -> list:
        if not isinstance(value, list) or not 0 < len(value) <= MAX_SUBUNITS:
            raise Malformed(f"{key} must be a list of 1..{MAX_SUBUNITS} [x, y]")
        return [_point(p, key) for p in value]

    return Check(read, lambda value: [list(p) for p in value])


def mapping() -> Check:
    """A map, kept as it is (the outcome's summary)."""
    return _kept_if(lambda value: type(value) is dict, "a map")


def nested(message_type: "type[Message]") -> Check:
    """A whole message inside this one (the goal a state frame relays)."""

    def read(value: Any, key: str, context: dict[str, Any]) -> Message:
        kind = message_type.wire_kind
        if (
            not isinstance(value, dict)
            or value.get("kind") != kind
            or value.get("v") != PROTOCOL_VERSION
        ):
            raise Malformed(f"{key} must be a {kind} message")
        return _read(message_type, value, {})

    return Check(read, lambda value: value.to_wire())


def nil_or(check: Check) -> Check:
    """Nil, or what ``check`` reads."""
    return Check(
        lambda value, key, context: (
            None if value is None else check.read(value, key, context)
        ),
        lambda value: None if value is None else check.write(value),
    )


# --- messages: one line per field ----------------------------------------------------


def wire(key: str, check: Check, optional: bool = False, **options: Any) -> Any:
    """A message field, sent as ``key`` and read through ``check``.

    Args:
        key: the field's key in the message's msgpack map.
        check: what a receiver accepts, and how the value is written.
        optional: senders may leave the key out; the field then takes its default.
        **options: ``default`` or ``default_factory``, as for ``dataclasses.field``.
    """
    return field(metadata={"wire": (key, check, optional)}, **options)


class Message:
    """A message of the protocol: a frozen dataclass of ``wire`` fields.

    A subclass names its kind and its largest payload in its class statement:
    ``class CommandMessage(Message, kind="command", max_bytes=4096)``.
    """

    wire_kind: ClassVar[str]
    max_bytes: ClassVar[int]

    def __init_subclass__(
        cls, kind: str, max_bytes: int = MAX_BYTES, **kwargs: Any
    ) -> None:
        super().__init_subclass__(**kwargs)
        cls.wire_kind, cls.max_bytes = kind, max_bytes

    def to_wire(self) -> dict[str, Any]:
        """This message as the plain map that ``encode`` packs."""
        wire_map = {"v": PROTOCOL_VERSION, "kind": self.wire_kind}
        for entry in _fields_of(type(self)):
            wire_map[entry.key] = entry.check.write(getattr(self, entry.name))
        return wire_map

    def cross_check(self) -> None:
        """Raise ``Malformed`` if fields that are each fine contradict each other."""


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

    @property
    def subunit_count(self) -> int:
        """N."""
        return len(self.x_m)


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
    (as ``bcsr sim --seed``), with the ``failed`` subunits failed and every other one
    live, in ``arena`` (with a corridor's ``corridor_width_m``) from the ``start``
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


# --- the codec: one encode, one decode -----------------------------------------------

AnyMessage = TypeVar("AnyMessage", bound=Message)
Frozen = TypeVar("Frozen")


class _Field(NamedTuple):
    """One field of a message as the codec sees it."""

    name: str
    key: str
    check: Check
    optional: bool
    default: Callable[[], Any]


_FIELDS: dict[type, tuple[_Field, ...]] = {}


def _fields_of(message_type: type) -> tuple[_Field, ...]:
    """Every field of a message type, in declaration order (read once, then kept)."""
    entries = _FIELDS.get(message_type)
    if entries is None:
        # ``_read`` builds messages without ``__init__``: there must be nothing else
        # that ``__init__`` would do.
        assert not hasattr(message_type, "__post_init__"), message_type
        entries = _FIELDS[message_type] = tuple(
            _Field(f.name, key, check, optional, _default_of(f))
            for f in fields(message_type)
            for key, check, optional in [f.metadata["wire"]]
        )
    return entries


def _default_of(message_field: Field) -> Callable[[], Any]:
    if message_field.default_factory is not MISSING:
        return message_field.default_factory
    return lambda: message_field.default


def encode(message: Message) -> bytes:
    """The msgpack bytes of a message."""
    return msgpack.packb(message.to_wire(), use_bin_type=True)


@dataclass
class DecodeResult:
    """A decoded message, or why it was dropped."""

    message: Any = None
    error: str = ""


def decode(
    payload: bytes, message_type: type[AnyMessage], **context: Any
) -> DecodeResult:
    """A message of ``message_type`` from bytes, or the reason it is malformed.

    Args:
        payload: the bytes received.
        message_type: the message expected on this key.
        **context: what the receiver knows that bounds the message: ``subunit_count``
            (the ids a command or a reset may name), ``subunit_id`` (an agent reading a
            state frame checks only its own entries of the per-subunit arrays).

    Raises:
        KeyError: a check needs context the caller did not give (a command or a
            reset decoded without ``subunit_count``): a bug, not bad input.
    """
    try:
        data = _unpack(payload, message_type.wire_kind, message_type.max_bytes)
        return DecodeResult(_read(message_type, data, context))
    except Malformed as error:
        return DecodeResult(error=str(error))


def _unpack(payload: bytes, kind: str, max_bytes: int) -> dict[str, Any]:
    """The envelope: size, msgpack, protocol version and kind."""
    if len(payload) > max_bytes:
        raise Malformed(f"{len(payload)} bytes is over the {max_bytes} byte limit")
    try:
        data = msgpack.unpackb(
            payload,
            raw=False,
            strict_map_key=True,
            max_array_len=4 * MAX_SUBUNITS,
            max_map_len=64,
        )
    except Exception as error:  # msgpack raises many types on garbage
        raise Malformed(f"not msgpack: {type(error).__name__}") from None
    if not isinstance(data, dict):
        raise Malformed("not a map")
    if data.get("v") != PROTOCOL_VERSION:
        raise Malformed(
            f"protocol version {data.get('v')!r}, expected {PROTOCOL_VERSION}"
        )
    if data.get("kind") != kind:
        raise Malformed(f"kind {data.get('kind')!r}, expected {kind!r}")
    return data


def _read(
    message_type: type[AnyMessage], data: dict[str, Any], context: dict[str, Any]
) -> AnyMessage:
    """A message from its unpacked map, every field read through its check."""
    values = {}
    for field_name, key, check, optional, default in _fields_of(message_type):
        if optional and key not in data:
            values[field_name] = default()  # an older sender
        else:
            values[field_name] = check.read(data.get(key), key, context)
    message = _instance(message_type, values)
    message.cross_check()
    return message


def _instance(frozen_type: type[Frozen], values: dict[str, Any]) -> Frozen:
    """An instance of a frozen dataclass with every field in ``values``.

    Its ``__init__`` would set the fields one by one through ``object.__setattr__``:
    this is several times faster, on every message received. The caller gives every
    field, and the dataclass has no ``__post_init__``.
    """
    instance = object.__new__(frozen_type)
    instance.__dict__.update(values)
    return instance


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
            data = _unpack(payload, StateFrame.wire_kind, StateFrame.max_bytes)
            raw_goal = data.get("goal")
            data["goal"] = None  # read below, unless it is the goal already known
            view = self._usual(data)
            if view is None:
                frame = _read(StateFrame, data, {"subunit_id": self.subunit_id})
                view = self._own_part(frame)
            # Last, so the goal remembered is always that of the last frame returned.
            view["goal"], view["goal_changed"] = self._goal_of(raw_goal)
            return DecodeResult(_instance(SubunitView, view))
        except Malformed as error:
            return DecodeResult(error=str(error))

    def _usual(self, data: dict[str, Any]) -> dict[str, Any] | None:
        """The view of a frame as the world sends it, or None to ask the codec.

        Accepts only what the codec accepts (``StateFrame``'s checks, in one test).
        """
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
                _integer(numbers[0], "seq", 0, SEQUENCE_MAX)
                _integer(numbers[1], "state_seq", 0, SEQUENCE_MAX)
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
        self._keys = tuple(entry.key for entry in _fields_of(CommandMessage)[1:])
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

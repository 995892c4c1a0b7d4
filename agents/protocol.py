"""The bcsr wire protocol: zenoh key expressions and msgpack messages.

Every process imports this module and nothing else to speak to the others, so a
hardware bridge can stand in for the world process by speaking it. ``docs/protocol.md``
describes the same in prose. Decoding never raises on bad input: it returns ``None``
and says why, so a receiver can drop the message and count it.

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
from dataclasses import dataclass, field
from typing import Any

import msgpack

PROTOCOL_VERSION = 1
"""Bumped whenever a message's fields change meaning; receivers drop other versions."""

MAX_SUBUNITS = 1024
"""Largest robot a message may describe: bounds every array a receiver accepts."""

_ROBOT_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
LIFTER_BEHAVIOURS = ("vibrate", "align", "rock")
TASKS = ("track", "shape")
COSTS = ("linearised", "exact")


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


@dataclass(frozen=True)
class StateFrame:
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

    seq: int
    time_s: float
    x_m: list[float]
    y_m: list[float]
    heading_rad: list[float]
    centre_m: tuple[float, float] = (0.0, 0.0)
    goal: "GoalMessage | None" = None
    failed: list[int] = field(default_factory=list)
    jam_level: float = 0.0
    dropped: int = 0
    lockstep: bool = False
    episode: int = 0

    @property
    def subunit_count(self) -> int:
        """N."""
        return len(self.x_m)

    def to_wire(self) -> dict[str, Any]:
        """This message as the plain dict that ``encode`` packs."""
        return {
            "v": PROTOCOL_VERSION,
            "kind": "state",
            "seq": self.seq,
            "t": self.time_s,
            "x": self.x_m,
            "y": self.y_m,
            "th": self.heading_rad,
            "centre": list(self.centre_m),
            "goal": self.goal.to_wire() if self.goal is not None else None,
            "failed": self.failed,
            "jam": self.jam_level,
            "dropped": self.dropped,
            "lockstep": self.lockstep,
            "episode": self.episode,
        }


@dataclass(frozen=True)
class GoalMessage:
    """The coordinator's broadcast: what every subunit's law needs besides its pose.

    ``state_seq`` is the state frame the goal was computed from; subunits act on it
    from the next tick on. Tracking: ``target_m`` (each subunit turns it into α with the
    frame's centre), ``lifters`` what lifters do (Algorithm 1's mode), ``cost`` the role
    rule. Shapes: ``desired_m`` lists every subunit's desired (x, y). ``jam`` switches
    every pump. ``done`` says the task has ended.
    """

    seq: int
    state_seq: int
    task: str
    jam: bool = False
    lifters: str = "vibrate"
    cost: str = "linearised"
    target_m: tuple[float, float] | None = None
    desired_m: list[tuple[float, float]] | None = None
    done: bool = False

    def to_wire(self) -> dict[str, Any]:
        """This message as the plain dict that ``encode`` packs."""
        return {
            "v": PROTOCOL_VERSION,
            "kind": "goal",
            "seq": self.seq,
            "state_seq": self.state_seq,
            "task": self.task,
            "jam": self.jam,
            "lifters": self.lifters,
            "cost": self.cost,
            "target": list(self.target_m) if self.target_m is not None else None,
            "desired": [list(p) for p in self.desired_m]
            if self.desired_m is not None
            else None,
            "done": self.done,
        }


@dataclass(frozen=True)
class CommandMessage:
    """One agent's command: its wheg's η and its pump, answering one state frame.

    ``safe_stop``: the agent has lost the world (no state within its watchdog) and asks
    for no drive, no vibration and no pump; ``eta`` is then 0.
    """

    subunit_id: int
    seq: int
    state_seq: int
    eta: int
    pump_on: bool
    safe_stop: bool = False

    def to_wire(self) -> dict[str, Any]:
        """This message as the plain dict that ``encode`` packs."""
        return {
            "v": PROTOCOL_VERSION,
            "kind": "command",
            "id": self.subunit_id,
            "seq": self.seq,
            "state_seq": self.state_seq,
            "eta": self.eta,
            "pump": self.pump_on,
            "stop": self.safe_stop,
        }


@dataclass(frozen=True)
class EventMessage:
    """Something the world noticed. ``wall_time_s`` is ``time.time()`` at detection.

    Kinds: ``failed`` (a subunit's agent left, or never joined), ``rejoined``,
    ``started`` (the run's first tick), ``stopped``.
    """

    kind: str
    subunit_id: int | None
    time_s: float
    wall_time_s: float
    detail: str = ""

    def to_wire(self) -> dict[str, Any]:
        """This message as the plain dict that ``encode`` packs."""
        return {
            "v": PROTOCOL_VERSION,
            "kind": "event",
            "event": self.kind,
            "id": self.subunit_id,
            "t": self.time_s,
            "wall": self.wall_time_s,
            "detail": self.detail,
        }


@dataclass(frozen=True)
class OutcomeMessage:
    """The coordinator's report at the end of a task (the run's JSON summary)."""

    summary: dict[str, Any]

    def to_wire(self) -> dict[str, Any]:
        """This message as the plain dict that ``encode`` packs."""
        return {"v": PROTOCOL_VERSION, "kind": "outcome", "summary": self.summary}


@dataclass(frozen=True)
class ResetMessage:
    """A request to a world serving episodes (``bcsr world --serve``) to start one.

    ``seq`` names the episode (its frames carry it as ``episode``; choose one not used
    before, and > 0). The world rebuilds its robot at the initial rotation of ``seed``
    (as ``bcsr sim --seed``), with the ``failed`` subunits failed and every other one
    live, in ``arena`` (with a corridor's ``corridor_width_m``) from the ``start``
    configuration, and ends the episode after ``max_ticks`` ticks, when a goal says
    done, or when the next reset comes. A world that cannot do what a reset asks drops
    it, counts it and says why in its log.
    """

    seq: int
    seed: int
    max_ticks: int
    failed: list[int] = field(default_factory=list)
    arena: str = "open"
    corridor_width_m: float = 0.4
    start: str = "circle"
    subunits: int = 0
    """The robot size the sender expects (0: not said); another size is refused."""

    def to_wire(self) -> dict[str, Any]:
        """This message as the plain dict that ``encode`` packs."""
        return {
            "v": PROTOCOL_VERSION,
            "kind": "reset",
            "seq": self.seq,
            "seed": self.seed,
            "max_ticks": self.max_ticks,
            "failed": self.failed,
            "arena": self.arena,
            "corridor_width": self.corridor_width_m,
            "start": self.start,
            "subunits": self.subunits,
        }


Message = (
    StateFrame
    | GoalMessage
    | CommandMessage
    | EventMessage
    | OutcomeMessage
    | ResetMessage
)


def encode(message: Message) -> bytes:
    """The msgpack bytes of a message."""
    return msgpack.packb(message.to_wire(), use_bin_type=True)


class Malformed(ValueError):
    """Raised inside decoding; ``decode_*`` turn it into ``None``."""


def _unpack(payload: bytes, kind: str, max_bytes: int = 1 << 20) -> dict[str, Any]:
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


def _integer(data: dict[str, Any], key: str, low: int, high: int) -> int:
    value = data.get(key)
    if (
        isinstance(value, bool)
        or not isinstance(value, int)
        or not low <= value <= high
    ):
        raise Malformed(f"{key} must be an integer in [{low}, {high}], got {value!r}")
    return value


def _real(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise Malformed(f"{key} must be a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise Malformed(f"{key} must be finite, got {value}")
    return value


def _reals(data: dict[str, Any], key: str, length: int | None = None) -> list[float]:
    values = data.get(key)
    if not isinstance(values, list) or not 0 < len(values) <= MAX_SUBUNITS:
        raise Malformed(f"{key} must be a list of 1..{MAX_SUBUNITS} numbers")
    if length is not None and len(values) != length:
        raise Malformed(f"{key} has {len(values)} entries, expected {length}")
    # Fast path, run by every agent on every frame: all floats with a finite sum means
    # every entry is finite (a NaN or an infinity makes the sum non-finite).
    if all(type(v) is float for v in values) and math.isfinite(sum(values)):
        return values
    return [_real(v, key) for v in values]


def _flag(data: dict[str, Any], key: str) -> bool:
    value = data.get(key)
    if not isinstance(value, bool):
        raise Malformed(f"{key} must be true or false, got {value!r}")
    return value


def _choice(data: dict[str, Any], key: str, choices: tuple[str, ...]) -> str:
    value = data.get(key)
    if value not in choices:
        raise Malformed(f"{key} must be one of {choices}, got {value!r}")
    return value


def _point(value: Any, key: str) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise Malformed(f"{key} must be [x, y]")
    return (_real(value[0], key), _real(value[1], key))


@dataclass
class DecodeResult:
    """A decoded message, or why it was dropped."""

    message: Any = None
    error: str = ""


def decode_state(payload: bytes) -> DecodeResult:
    """A ``StateFrame`` from bytes, or the reason it is malformed."""
    try:
        data = _unpack(payload, "state")
        x = _reals(data, "x")
        n = len(x)
        failed = data.get("failed")
        if not isinstance(failed, list) or len(failed) > n:
            raise Malformed("failed must be a list of subunit ids")
        failed_ids = [_integer({"id": i}, "id", 0, n - 1) for i in failed]
        jam = _real(data.get("jam"), "jam")
        if not 0.0 <= jam <= 1.0:
            raise Malformed(f"jam must be within [0, 1], got {jam}")
        goal = data.get("goal")
        if goal is not None:
            if (
                not isinstance(goal, dict)
                or goal.get("kind") != "goal"
                or goal.get("v") != PROTOCOL_VERSION
            ):
                raise Malformed("goal must be a goal message or nil")
            goal = _goal_from(goal)
        return DecodeResult(
            StateFrame(
                seq=_integer(data, "seq", 0, 2**62),
                time_s=_real(data.get("t"), "t"),
                x_m=x,
                y_m=_reals(data, "y", n),
                heading_rad=_reals(data, "th", n),
                centre_m=_point(data.get("centre"), "centre"),
                failed=failed_ids,
                jam_level=jam,
                dropped=_integer(data, "dropped", 0, 2**62),
                lockstep=_flag(data, "lockstep"),
                goal=goal,
                episode=_integer(data, "episode", 0, 2**62) if "episode" in data else 0,
            )
        )
    except Malformed as error:
        return DecodeResult(error=str(error))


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
    goal: "GoalMessage | None"
    goal_changed: bool


_OWN_FIELDS = ("t", "x", "y", "th", "centre", "centre")
"""The names of the entries a subunit's agent reads, in ``SubunitViewDecoder`` order."""


class SubunitViewDecoder:
    """Decodes state frames for one subunit's agent, validating what it acts on.

    Every agent reads every frame, so this is the hottest decoding in the system: it
    checks the frame's envelope, the array lengths, this subunit's own pose, the
    centre and the goal, and leaves the other subunits' entries alone (``decode_state``
    checks everything). The goal's content is validated only when it changes, which
    for tracking is a few times per run.
    """

    def __init__(self, subunit_id: int) -> None:
        """A decoder for subunit ``subunit_id``."""
        self.subunit_id = subunit_id
        self._goal_content: dict[str, Any] | None = None
        self._goal: GoalMessage | None = None

    def decode(self, payload: bytes) -> DecodeResult:
        """A ``SubunitView`` from bytes, or the reason the frame is dropped."""
        try:
            data = _unpack(payload, "state")
            i = self.subunit_id
            x, y, th = data.get("x"), data.get("y"), data.get("th")
            if not (
                isinstance(x, list) and isinstance(y, list) and isinstance(th, list)
            ):
                raise Malformed("x, y and th must be lists")
            n = len(x)
            if not 0 < n <= MAX_SUBUNITS or len(y) != n or len(th) != n:
                raise Malformed("x, y and th must have 1..1024 entries each, alike")
            if i >= n:
                raise Malformed(f"subunit {i} is not in a frame of {n}")
            seq = data.get("seq")
            if type(seq) is not int or not 0 <= seq <= 2**62:
                seq = _integer(data, "seq", 0, 2**62)  # raises, saying why
            centre = data.get("centre")
            if not isinstance(centre, list) or len(centre) != 2:
                raise Malformed("centre must be [x, y]")
            # The usual frame: all finite floats, checked at once (a NaN or an
            # infinity makes the sum non-finite); otherwise one by one, saying which.
            own = [data.get("t"), x[i], y[i], th[i], centre[0], centre[1]]
            if not (
                all(type(v) is float for v in own) and math.isfinite(math.fsum(own))
            ):
                own = [_real(v, k) for v, k in zip(own, _OWN_FIELDS, strict=True)]
            # Last, so the goal remembered is always that of the last frame returned.
            goal, changed = self._goal_of(data.get("goal"))
            return DecodeResult(
                SubunitView(
                    seq,
                    own[0],
                    n,
                    (own[1], own[2]),
                    own[3],
                    (own[4], own[5]),
                    goal,
                    changed,
                )
            )
        except Malformed as error:
            return DecodeResult(error=str(error))

    def _goal_of(self, raw: Any) -> "tuple[GoalMessage | None, bool]":
        if raw is None:
            changed = self._goal is not None
            self._goal_content, self._goal = None, None
            return None, changed
        if (
            not isinstance(raw, dict)
            or raw.get("kind") != "goal"
            or raw.get("v") != PROTOCOL_VERSION
        ):
            raise Malformed("goal must be a goal message or nil")
        _integer(raw, "seq", 0, 2**62)
        _integer(raw, "state_seq", 0, 2**62)
        remembered = self._goal_content
        if remembered is not None:
            # Same content but for the sequence numbers: compare as whole maps (one
            # C-level comparison) with the remembered numbers set to these.
            remembered["seq"], remembered["state_seq"] = raw["seq"], raw["state_seq"]
            if raw == remembered:
                return self._goal, False
        goal = _goal_from(raw)
        self._goal_content, self._goal = dict(raw), goal
        return goal, True


class CommandEncoder:
    """Encodes one agent's commands, reusing one map: the agent's hottest write."""

    def __init__(self, subunit_id: int) -> None:
        """An encoder for subunit ``subunit_id``'s commands."""
        self._wire = CommandMessage(subunit_id, 0, 0, 0, False).to_wire()
        self._pack = msgpack.Packer(use_bin_type=True).pack

    def encode(
        self, seq: int, state_seq: int, eta: int, pump_on: bool, safe_stop: bool
    ) -> bytes:
        """The bytes of ``CommandMessage(subunit_id, seq, state_seq, eta, ...)``."""
        wire = self._wire
        wire["seq"], wire["state_seq"], wire["eta"] = seq, state_seq, eta
        wire["pump"], wire["stop"] = pump_on, safe_stop
        return self._pack(wire)


def _goal_from(data: dict[str, Any]) -> "GoalMessage":
    """Validate an unpacked goal map."""
    task = _choice(data, "task", TASKS)
    desired = None
    if task == "shape":
        raw = data.get("desired")
        if not isinstance(raw, list) or not 0 < len(raw) <= MAX_SUBUNITS:
            raise Malformed("a shape goal needs desired positions")
        desired = [_point(p, "desired") for p in raw]
    target = data.get("target")
    if task == "track" and target is None:
        raise Malformed("a tracking goal needs a target")
    return GoalMessage(
        seq=_integer(data, "seq", 0, 2**62),
        state_seq=_integer(data, "state_seq", 0, 2**62),
        task=task,
        jam=_flag(data, "jam"),
        lifters=_choice(data, "lifters", LIFTER_BEHAVIOURS),
        cost=_choice(data, "cost", COSTS),
        target_m=_point(target, "target") if target is not None else None,
        desired_m=desired,
        done=_flag(data, "done"),
    )


def decode_goal(payload: bytes) -> DecodeResult:
    """A ``GoalMessage`` from bytes, or the reason it is malformed."""
    try:
        return DecodeResult(_goal_from(_unpack(payload, "goal")))
    except Malformed as error:
        return DecodeResult(error=str(error))


def decode_command(payload: bytes, subunit_count: int) -> DecodeResult:
    """A ``CommandMessage`` from bytes, or why it is malformed or out of range."""
    try:
        data = _unpack(payload, "command", max_bytes=4096)
        get = data.get
        fields = (get("id"), get("seq"), get("state_seq"), get("eta"))
        flags = (get("pump"), get("stop"))
        # The world reads every agent's command every tick: check the usual case at
        # once, and only a failing command field by field, to say why.
        if not (
            all(type(v) is int for v in fields)
            and all(type(v) is bool for v in flags)
            and 0 <= fields[0] < subunit_count
            and 0 <= fields[1] <= 2**62
            and 0 <= fields[2] <= 2**62
            and -1 <= fields[3] <= 1
        ):
            _integer(data, "id", 0, subunit_count - 1)
            _integer(data, "seq", 0, 2**62)
            _integer(data, "state_seq", 0, 2**62)
            _integer(data, "eta", -1, 1)
            _flag(data, "pump")
            _flag(data, "stop")
        return DecodeResult(CommandMessage(*fields, *flags))
    except Malformed as error:
        return DecodeResult(error=str(error))


def decode_event(payload: bytes) -> DecodeResult:
    """An ``EventMessage`` from bytes, or the reason it is malformed."""
    try:
        data = _unpack(payload, "event")
        subunit = data.get("id")
        if subunit is not None:
            subunit = _integer(data, "id", 0, MAX_SUBUNITS - 1)
        kind = data.get("event")
        if not isinstance(kind, str):
            raise Malformed("event must be a string")
        detail = data.get("detail", "")
        return DecodeResult(
            EventMessage(
                kind=kind,
                subunit_id=subunit,
                time_s=_real(data.get("t"), "t"),
                wall_time_s=_real(data.get("wall"), "wall"),
                detail=detail if isinstance(detail, str) else "",
            )
        )
    except Malformed as error:
        return DecodeResult(error=str(error))


def decode_outcome(payload: bytes) -> DecodeResult:
    """An ``OutcomeMessage`` from bytes, or the reason it is malformed."""
    try:
        data = _unpack(payload, "outcome")
        summary = data.get("summary")
        if not isinstance(summary, dict):
            raise Malformed("summary must be a map")
        return DecodeResult(OutcomeMessage(summary=summary))
    except Malformed as error:
        return DecodeResult(error=str(error))


def _name(data: dict[str, Any], key: str, default: str) -> str:
    """An optional short lowercase name (the receiver checks it means something)."""
    value = data.get(key, default)
    if not isinstance(value, str) or not re.fullmatch(r"[a-z_]{1,32}", value):
        raise Malformed(f"{key} must be a short lowercase name, got {value!r}")
    return value


def _positive(data: dict[str, Any], key: str, default: float) -> float:
    """An optional positive finite number."""
    value = _real(data.get(key, default), key)
    if value <= 0.0:
        raise Malformed(f"{key} must be positive, got {value}")
    return value


def decode_reset(payload: bytes, subunit_count: int) -> DecodeResult:
    """A ``ResetMessage`` from bytes, or why it is malformed or out of range."""
    try:
        data = _unpack(payload, "reset", max_bytes=65536)
        failed = data.get("failed", [])
        if not isinstance(failed, list) or len(failed) > subunit_count:
            raise Malformed("failed must be a list of subunit ids")
        return DecodeResult(
            ResetMessage(
                seq=_integer(data, "seq", 1, 2**62),
                seed=_integer(data, "seed", 0, 2**62),
                max_ticks=_integer(data, "max_ticks", 1, 2**62),
                failed=sorted(
                    {_integer({"id": i}, "id", 0, subunit_count - 1) for i in failed}
                ),
                arena=_name(data, "arena", "open"),
                corridor_width_m=_positive(data, "corridor_width", 0.4),
                start=_name(data, "start", "circle"),
                subunits=_integer(data, "subunits", 0, MAX_SUBUNITS)
                if "subunits" in data
                else 0,
            )
        )
    except Malformed as error:
        return DecodeResult(error=str(error))

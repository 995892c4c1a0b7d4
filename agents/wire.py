"""How a message of the protocol is declared, encoded and decoded.

A message is a frozen dataclass whose fields are each declared once with ``wire``: the
field's key on the wire and the ``Check`` that reads it back (``integer``, ``real``,
``per_subunit``, …). One generic ``encode`` writes every message and one generic
``decode`` reads every message. Decoding never raises on bad input: it returns a
``DecodeResult`` with no message and says why, so a receiver can drop the message and
count it. The messages themselves are in ``bcsr.agents.protocol``.
"""

import math
import re
from collections.abc import Callable
from dataclasses import MISSING, Field, dataclass, field, fields
from typing import Any, ClassVar, NamedTuple, TypeVar

import msgpack

PROTOCOL_VERSION = 3
"""Bumped whenever a message's fields change meaning; receivers drop other versions."""

MAX_SUBUNITS = 1024
"""Largest robot a message may describe: bounds every array a receiver accepts."""

MAX_TAG_ID = 586
"""Largest fiducial id: the tag36h11 family has 587 codes (0..586)."""

SEQUENCE_MAX = 2**62
"""Largest sequence number a message may carry: within msgpack's integers with room to
spare, and never reached by a counter ticking for centuries."""

SEED_MAX = SEQUENCE_MAX
"""Largest seed a reset may carry: the seed bound for every module to import."""

MAX_BYTES = 1 << 20
"""Largest payload of the message kinds that name no smaller limit."""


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


def checked_integer(value: Any, key: str, low: int, high: int) -> int:
    """``value`` if an integer in [low, high]; else ``Malformed`` naming ``key``."""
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
    return Check(lambda value, key, context: checked_integer(value, key, low, high))


def known_subunit() -> Check:
    """A subunit id: an integer below the context's ``subunit_count``."""
    return Check(
        lambda value, key, context: checked_integer(
            value, key, 0, context["subunit_count"] - 1
        )
    )


def known_subunits(as_set: bool = False) -> Check:
    """Subunit ids, no more than there are subunits; ``as_set``: sorted, once each."""

    def read(value: Any, key: str, context: dict[str, Any]) -> list[int]:
        count = context["subunit_count"]
        if not isinstance(value, list) or len(value) > count:
            raise Malformed(f"{key} must be a list of subunit ids")
        ids = [checked_integer(i, key, 0, count - 1) for i in value]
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


def reals() -> Check:
    """0..MAX_SUBUNITS + 1 finite numbers (one per tag: the units' and a reference)."""

    def read(value: Any, key: str, context: dict[str, Any]) -> list[float]:
        if not isinstance(value, list) or len(value) > MAX_SUBUNITS + 1:
            raise Malformed(
                f"{key} must be a list of at most {MAX_SUBUNITS + 1} numbers"
            )
        return [_real(v, key) for v in value]

    return Check(read)


def tag_ids() -> Check:
    """0..MAX_SUBUNITS + 1 distinct fiducial tag ids, each 0..MAX_TAG_ID."""

    def read(value: Any, key: str, context: dict[str, Any]) -> list[int]:
        if not isinstance(value, list) or len(value) > MAX_SUBUNITS + 1:
            raise Malformed(
                f"{key} must be a list of at most {MAX_SUBUNITS + 1} tag ids"
            )
        ids = [checked_integer(i, key, 0, MAX_TAG_ID) for i in value]
        if len(set(ids)) != len(ids):
            raise Malformed(f"{key} lists a tag twice")
        return ids

    return Check(read)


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
        return read_message(message_type, value, {})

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
        for entry in fields_of(type(self)):
            wire_map[entry.key] = entry.check.write(getattr(self, entry.name))
        return wire_map

    def cross_check(self) -> None:
        """Raise ``Malformed`` if fields that are each fine contradict each other."""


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


def fields_of(message_type: type) -> tuple[_Field, ...]:
    """Every field of a message type, in declaration order (read once, then kept)."""
    entries = _FIELDS.get(message_type)
    if entries is None:
        # ``read_message`` builds messages without ``__init__``: there must be nothing
        # else that ``__init__`` would do.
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
        data = unpack_envelope(payload, message_type.wire_kind, message_type.max_bytes)
        return DecodeResult(read_message(message_type, data, context))
    except Malformed as error:
        return DecodeResult(error=str(error))


def unpack_envelope(payload: bytes, kind: str, max_bytes: int) -> dict[str, Any]:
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


def read_message(
    message_type: type[AnyMessage], data: dict[str, Any], context: dict[str, Any]
) -> AnyMessage:
    """A message from its unpacked map, every field read through its check."""
    values = {}
    for field_name, key, check, optional, default in fields_of(message_type):
        if optional and key not in data:
            values[field_name] = default()  # an older sender
        else:
            values[field_name] = check.read(data.get(key), key, context)
    message = frozen_instance(message_type, values)
    message.cross_check()
    return message


def frozen_instance(frozen_type: type[Frozen], values: dict[str, Any]) -> Frozen:
    """An instance of a frozen dataclass with every field in ``values``.

    Its ``__init__`` would set the fields one by one through ``object.__setattr__``:
    this is several times faster, on every message received. The caller gives every
    field, and the dataclass has no ``__post_init__``.
    """
    instance = object.__new__(frozen_type)
    instance.__dict__.update(values)
    return instance

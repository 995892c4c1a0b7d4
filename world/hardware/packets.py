"""The units' wire format: ASCII packets, each ended by ``/``.

Host to unit: ``<speed>_<mode>/``, with ``speed`` a PWM value 0..255 and ``mode`` a
code of the robot file's mode table (``config.ModeTable``): one mode per packet.

Unit to host: an optional prefix of up to 16 letters or digits and ``_``, then a map of
exactly three fields in any order, keys in single or double quotes::

    [prefix "_"] "{" "acc": [a, a, a] ", " "rot": [x, y, z, w] ", " "dist": d "}" "/"

``acc`` is the accelerometer (g), ``rot`` the IMU's orientation as a quaternion and
``dist`` the range sensor (mm). The lab's host code read this with ``eval()``; here a
packet is matched against this grammar and its numbers read with ``float``, nothing
else, and one that does not match, or whose values are out of range, is refused with
the reason (``PacketError``), for the link to count and drop.
"""

import math
import re
from dataclasses import dataclass

MAX_PACKET_BYTES = 256
"""Longest packet a unit may send, delimiter excluded; a longer one, or this many
bytes buffered without a delimiter, drops the link (``Framer``)."""

DELIMITER = b"/"

MAX_ACCELERATION_G = 16.0
"""The IMU's largest range (an MPU-6050-class part reads at most ±16 g)."""
MAX_DISTANCE_MM = 10_000.0
"""Far beyond the range sensor's 4 m: a reading past it is garbage."""
QUATERNION_NORM_TOLERANCE = 0.1
"""A unit quaternion's norm within 1 ± this; an IMU's output is normalised."""

_NUMBER = r"[-+]?(?:\d{1,12}(?:\.\d{0,12})?|\.\d{1,12})(?:[eE][-+]?\d{1,3})?"
_LIST = rf"\[\s*{_NUMBER}(?:\s*,\s*{_NUMBER})*\s*\]"
_KEY = r"""(?P<quote>['"])(?P<key>acc|rot|dist)(?P=quote)"""
_FIELD = re.compile(rf"\s*{_KEY}\s*:\s*(?P<value>{_LIST}|{_NUMBER})\s*")
_ANY_FIELD = rf"""\s*['"](?:acc|rot|dist)['"]\s*:\s*(?:{_LIST}|{_NUMBER})\s*"""
_BODY = re.compile(rf"{_ANY_FIELD}(?:,{_ANY_FIELD})*")
_PACKET = re.compile(r"(?:(?P<prefix>[A-Za-z0-9]{0,16})_)?\{(?P<body>[^{}]*)\}")


class PacketError(ValueError):
    """A packet that does not follow the grammar, or holds values out of range."""


class FramingError(PacketError):
    """A unit's byte stream that cannot be framed: a packet too long."""


@dataclass(frozen=True)
class UnitReading:
    """One packet from a unit: its IMU and range sensor."""

    acceleration_g: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float]
    distance_mm: float
    prefix: str = ""

    @property
    def yaw_rad(self) -> float:
        """The orientation's rotation about the vertical."""
        x, y, z, w = self.orientation_xyzw
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def encode_command(speed: int, mode: int) -> bytes:
    """The packet that sets a unit's speed and mode."""
    if not (type(speed) is int and 0 <= speed <= 255):
        raise ValueError(f"speed must be an integer 0..255, got {speed!r}")
    if type(mode) is not int:
        raise ValueError(f"mode must be an integer, got {mode!r}")
    return f"{speed}_{mode}/".encode("ascii")


def parse_command(packet: bytes) -> tuple[int, int]:
    """(speed, mode) from a host's packet without its delimiter (the emulator's)."""
    match = re.fullmatch(rb"(\d{1,3})_(-?\d{1,2})", packet)
    if match is None:
        raise PacketError(f"not a command packet: {packet[:40]!r}")
    speed = int(match.group(1))
    if speed > 255:
        raise PacketError(f"speed {speed} is above 255")
    return speed, int(match.group(2))


def encode_reading(reading: UnitReading) -> bytes:
    """A unit's packet for ``reading`` (the emulator's side), in the lab's format."""
    prefix = f"{reading.prefix}_" if reading.prefix else ""
    acc = ", ".join(f"{v:.4f}" for v in reading.acceleration_g)
    rot = ", ".join(f"{v:.6f}" for v in reading.orientation_xyzw)
    body = f'{{"acc": [{acc}], "rot": [{rot}], "dist": {reading.distance_mm:.1f}}}'
    return f"{prefix}{body}/".encode("ascii")


def parse_reading(packet: bytes) -> UnitReading:
    """A unit's packet, without its delimiter, read by the grammar; or PacketError."""
    if len(packet) > MAX_PACKET_BYTES:
        raise PacketError(f"packet of {len(packet)} bytes, over {MAX_PACKET_BYTES}")
    try:
        text = packet.decode("ascii")
    except UnicodeDecodeError:
        raise PacketError("packet is not ASCII") from None
    match = _PACKET.fullmatch(text.strip())
    if match is None:
        raise PacketError(f"packet does not follow the grammar: {text[:40]!r}")
    body = match.group("body")
    if _BODY.fullmatch(body) is None:
        raise PacketError(f"fields do not follow the grammar: {body[:40]!r}")
    fields: dict[str, list[float]] = {}
    for field in _FIELD.finditer(body):
        key = field.group("key")
        if key in fields:
            raise PacketError(f"field {key!r} given twice")
        fields[key] = [float(v) for v in re.findall(_NUMBER, field.group("value"))]
    return _checked(fields, match.group("prefix") or "")


def _checked(fields: dict[str, list[float]], prefix: str) -> UnitReading:
    if set(fields) != {"acc", "rot", "dist"}:
        missing = sorted({"acc", "rot", "dist"} - set(fields))
        raise PacketError(f"packet lacks {', '.join(missing)}")
    acc, rot, dist = fields["acc"], fields["rot"], fields["dist"]
    if len(acc) != 3 or len(rot) != 4 or len(dist) != 1:
        raise PacketError("acc needs 3 numbers, rot 4 and dist 1")
    if not all(math.isfinite(v) for v in (*acc, *rot, *dist)):
        raise PacketError("a value is not finite")
    if max(abs(v) for v in acc) > MAX_ACCELERATION_G:
        raise PacketError(f"acceleration beyond ±{MAX_ACCELERATION_G} g")
    norm = math.sqrt(sum(v * v for v in rot))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise PacketError(f"rot is not a unit quaternion (norm {norm:.3g})")
    if not 0.0 <= dist[0] <= MAX_DISTANCE_MM:
        raise PacketError(f"dist {dist[0]:.6g} mm out of 0..{MAX_DISTANCE_MM:.0f}")
    return UnitReading(
        (acc[0], acc[1], acc[2]), (rot[0], rot[1], rot[2], rot[3]), dist[0], prefix
    )


class Framer:
    """Cuts one link's byte stream into packets at ``/``, with a length cap."""

    def __init__(self, max_packet_bytes: int = MAX_PACKET_BYTES) -> None:
        self.max_packet_bytes = max_packet_bytes
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[bytes]:
        """The whole packets ``data`` completes, delimiters dropped.

        Raises ``FramingError`` when a packet is longer than the cap, or as many bytes
        are buffered with no delimiter: the stream can no longer be trusted to be
        in step, and the link is dropped.
        """
        self._buffer += data
        *packets, rest = bytes(self._buffer).split(DELIMITER)
        self._buffer = bytearray(rest)
        if any(len(p) > self.max_packet_bytes for p in packets):
            raise FramingError(f"a packet over {self.max_packet_bytes} bytes")
        if len(rest) > self.max_packet_bytes:
            raise FramingError(
                f"{len(rest)} bytes buffered without a delimiter "
                f"(over {self.max_packet_bytes})"
            )
        return packets  # an empty one too: it is not a reading, so it is counted

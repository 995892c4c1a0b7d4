"""The robot file (``--robot FILE.toml``): everything the bridge knows of one robot.

Units (id, port, tag, heading offset, drive sign, allowed address), the mode table,
the tracker and its calibration, and the rates and timeouts. Read once, checked
whole: an unknown key, a missing one or a value out of range is a ``ConfigError``
naming the key, so a typo never silently falls back to a default. ``docs/hardware.md``
shows a whole file; ``bcsr emulate --write-robot FILE`` writes one for the rig.
"""

import ipaddress
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bcsr.agents.protocol import MAX_TAG_ID, check_robot_name

FIRST_UNIT_PORT = 10000
"""The lab's host code: unit ``id`` connects to port 10000 + id."""


class ConfigError(ValueError):
    """A robot file that cannot be used, and why."""


@dataclass(frozen=True)
class UnitConfig:
    """One subunit's unit: where it connects, which tag it wears, how it is mounted."""

    id: int
    port: int
    tag: int
    heading_offset_deg: float = 0.0
    """Added to the tag's heading to give the subunit's outward heading."""
    drive_sign: int = 1
    """−1 for a unit whose motor is wired the other way round: η is flipped."""
    address: str | None = None
    """If given, only a connection from this address is taken for this unit."""


@dataclass(frozen=True)
class ModeTable:
    """The firmware's mode codes and speeds (``docs/hardware.md``: what we expect)."""

    off: int = 0
    forward: int = 1
    backward: int = -1
    vibrate: int = 3
    pump: int = 2
    drive_speed: int = 255
    vibrate_speed: int = 255
    pump_speed: int = 255
    pump_first: bool = True
    """One mode per packet: while a subunit's pump is wanted and the membrane is not
    yet jammed, the unit pumps instead of driving (the lab jammed first, then drove)."""


@dataclass(frozen=True)
class TrackerConfig:
    """Where poses come from, and how image coordinates become floor coordinates."""

    source: str = "bus"
    """``bus``: an external tracker publishes ``tracker/poses``; ``camera``: this
    bridge detects the tags itself (``bcsr[hardware]``)."""
    url: str = ""
    """Camera: an OpenCV source (a device number, a file, an MJPEG URL)."""
    reference_tag: int = 0
    tag_size_m: float = 0.05
    camera_matrix: tuple[float, float, float, float] | None = None
    """fx, fy, cx, cy in pixels: the reference tag's pose gives the floor."""
    homography: tuple[tuple[float, ...], ...] | None = None
    """Or a 3 × 3 homography from pixels to floor metres (no reference tag needed)."""
    quad_decimate: float = 2.0
    """The detector's image decimation for finding quads (pupil-apriltags): 2 finds
    5 cm tags at 600 px/m in 0.15 s a 1080p frame here; 3 is twice as fast and may
    miss some."""


@dataclass(frozen=True)
class RatesConfig:
    """How often, and how long before something counts as lost."""

    command_hz: float = 20.0
    """Most packets per unit per second."""
    resend_s: float = 0.25
    """A unit that has had no packet this long gets its standing command again, so
    that only a lost link makes it stop on its own (the firmware's 0.5 s,
    docs/hardware.md). Longer than the agents' 0.1 s tick on purpose: while they
    answer every tick, their commands pace the unit, and a timed resend would only
    take the slot the next change needs."""
    link_timeout_s: float = 1.0
    """A unit silent this long is failed ("link down")."""
    tag_timeout_s: float = 1.0
    """A tag unseen this long fails its subunit ("not tracked")."""
    all_off_repeats: int = 5
    """All-off is sent this many times, a command period apart, when the bridge
    stops."""
    control_period_s: float = 0.1


@dataclass(frozen=True)
class RobotConfig:
    """A whole robot file."""

    units: tuple[UnitConfig, ...]
    robot: str = "robot"
    host: str = "127.0.0.1"
    subunit_spacing_m: float = 0.18
    modes: ModeTable = field(default_factory=ModeTable)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    rates: RatesConfig = field(default_factory=RatesConfig)

    @property
    def subunit_count(self) -> int:
        """N."""
        return len(self.units)


def load(path: str | Path) -> RobotConfig:
    """The robot file at ``path``, checked; ``ConfigError`` says what is wrong."""
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except OSError as error:
        raise ConfigError(f"cannot read robot file {path}: {error.strerror}") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"robot file {path} is not TOML: {error}") from None
    try:
        return from_mapping(data)
    except ConfigError as error:
        raise ConfigError(f"robot file {path}: {error}") from None


def from_mapping(data: dict[str, Any]) -> RobotConfig:
    """A robot file already parsed (a dict), checked."""
    top = _Section(data, "")
    units_data = top.take("units", list)
    if not units_data:
        raise ConfigError("needs at least one [[units]] table")
    units = tuple(_unit(entry, k) for k, entry in enumerate(units_data))
    config = RobotConfig(
        units=units,
        robot=top.take("robot", str, "robot"),
        host=top.take("host", str, "127.0.0.1"),
        subunit_spacing_m=top.number("subunit_spacing_m", 0.18, low=0.0, positive=True),
        modes=_modes(_Section(top.take("modes", dict, {}), "modes.")),
        tracker=_tracker(_Section(top.take("tracker", dict, {}), "tracker.")),
        rates=_rates(_Section(top.take("rates", dict, {}), "rates.")),
    )
    top.done()
    _cross_check(config)
    return config


class _Section:
    """One table of the file: typed reads, and a complaint about keys left over."""

    def __init__(self, data: Any, prefix: str) -> None:
        if not isinstance(data, dict):
            raise ConfigError(f"{prefix.rstrip('.') or 'the file'} must be a table")
        self.data, self.prefix = data, prefix
        self.read: set[str] = set()

    def take(self, key: str, kind: type, default: Any = ...) -> Any:
        self.read.add(key)
        if key not in self.data:
            if default is ...:
                raise ConfigError(f"{self.prefix}{key} is missing")
            return default
        value = self.data[key]
        if kind is float and type(value) is int:
            value = float(value)
        if type(value) is not kind:
            raise ConfigError(
                f"{self.prefix}{key} must be {kind.__name__}, got {value!r:.40}"
            )
        return value

    def number(
        self,
        key: str,
        default: float = ...,  # type: ignore[assignment]
        low: float = -math.inf,
        high: float = math.inf,
        positive: bool = False,
    ) -> float:
        value = self.take(key, float, default)
        if not (math.isfinite(value) and low <= value <= high) or (
            positive and value <= 0
        ):
            bound = "positive" if positive else f"within [{low}, {high}]"
            raise ConfigError(f"{self.prefix}{key} must be {bound}, got {value}")
        return value

    def integer(
        self,
        key: str,
        default: int = ...,  # type: ignore[assignment]
        low: int = 0,
        high: int = 2**31,
    ) -> int:
        value = self.take(key, int, default)
        if not low <= value <= high:
            raise ConfigError(f"{self.prefix}{key} must be {low}..{high}, got {value}")
        return value

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.read)
        if unknown:
            raise ConfigError(
                f"unknown key{'s' * (len(unknown) > 1)} "
                + ", ".join(self.prefix + k for k in unknown)
            )


def _unit(entry: Any, index: int) -> UnitConfig:
    section = _Section(entry, f"units[{index}].")
    unit_id = section.integer("id", high=1023)
    address = section.take("address", str, None)
    if address is not None:
        try:
            ipaddress.ip_address(address)
        except ValueError:
            raise ConfigError(
                f"units[{index}].address must be an IP address, got {address!r}"
            ) from None
    unit = UnitConfig(
        id=unit_id,
        port=section.integer("port", FIRST_UNIT_PORT + unit_id, low=1, high=65535),
        tag=section.integer("tag", high=MAX_TAG_ID),
        heading_offset_deg=section.number("heading_offset_deg", 0.0, -360.0, 360.0),
        drive_sign=section.integer("drive_sign", 1, low=-1, high=1),
        address=address,
    )
    if unit.drive_sign == 0:
        raise ConfigError(f"units[{index}].drive_sign must be 1 or -1")
    section.done()
    return unit


def _modes(section: _Section) -> ModeTable:
    defaults = ModeTable()
    codes = {
        name: section.integer(name, getattr(defaults, name), low=-99, high=99)
        for name in ("off", "forward", "backward", "vibrate", "pump")
    }
    if len(set(codes.values())) != len(codes):
        raise ConfigError(f"modes must be five different codes, got {codes}")
    speeds = {
        name: section.integer(name, 255, low=0, high=255)
        for name in ("drive_speed", "vibrate_speed", "pump_speed")
    }
    table = ModeTable(
        **codes, **speeds, pump_first=section.take("pump_first", bool, True)
    )
    section.done()
    return table


def _tracker(section: _Section) -> TrackerConfig:
    source = section.take("source", str, "bus")
    if source not in ("bus", "camera"):
        raise ConfigError(f"tracker.source must be 'bus' or 'camera', got {source!r}")
    matrix = section.take("camera_matrix", list, None)
    if matrix is not None:
        if len(matrix) != 4 or not all(
            type(v) in (int, float) and math.isfinite(v) and v > 0 for v in matrix
        ):
            raise ConfigError("tracker.camera_matrix must be 4 positive numbers")
        matrix = tuple(float(v) for v in matrix)
    homography = section.take("homography", list, None)
    if homography is not None:
        if len(homography) != 3 or not all(
            isinstance(row, list)
            and len(row) == 3
            and all(type(v) in (int, float) and math.isfinite(v) for v in row)
            for row in homography
        ):
            raise ConfigError("tracker.homography must be 3 rows of 3 numbers")
        homography = tuple(tuple(float(v) for v in row) for row in homography)
    config = TrackerConfig(
        source=source,
        url=section.take("url", str, ""),
        reference_tag=section.integer("reference_tag", 0, high=MAX_TAG_ID),
        tag_size_m=section.number("tag_size_m", 0.05, positive=True, high=1.0),
        camera_matrix=matrix,
        homography=homography,
        quad_decimate=section.number("quad_decimate", 2.0, low=1.0, high=8.0),
    )
    section.done()
    if source == "camera":
        if not config.url:
            raise ConfigError("tracker.url is needed with tracker.source = 'camera'")
        if (matrix is None) == (homography is None):
            raise ConfigError(
                "a camera tracker needs tracker.camera_matrix (floor from the "
                "reference tag) or tracker.homography, not both"
            )
    return config


def _rates(section: _Section) -> RatesConfig:
    rates = RatesConfig(
        command_hz=section.number("command_hz", 20.0, high=20.0, positive=True),
        resend_s=section.number("resend_s", 0.25, low=0.05, high=0.4),
        link_timeout_s=section.number("link_timeout_s", 1.0, high=60.0, positive=True),
        tag_timeout_s=section.number("tag_timeout_s", 1.0, high=60.0, positive=True),
        all_off_repeats=section.integer("all_off_repeats", 5, low=1, high=100),
        control_period_s=section.number(
            "control_period_s", 0.1, high=10.0, positive=True
        ),
    )
    section.done()
    return rates


def _cross_check(config: RobotConfig) -> None:
    try:
        check_robot_name(config.robot)
    except ValueError as error:
        raise ConfigError(str(error)) from None
    try:
        ipaddress.ip_address(config.host)
    except ValueError:
        raise ConfigError(f"host must be an IP address, got {config.host!r}") from None
    ids = sorted(u.id for u in config.units)
    if ids != list(range(len(ids))):
        raise ConfigError(f"unit ids must be 0..{len(ids) - 1}, once each; got {ids}")
    for what, values in (
        ("port", [u.port for u in config.units]),
        ("tag", [u.tag for u in config.units]),
    ):
        if len(set(values)) != len(values):
            raise ConfigError(f"two units share a {what}: {sorted(values)}")
    if config.tracker.reference_tag in {u.tag for u in config.units}:
        raise ConfigError(
            f"tracker.reference_tag {config.tracker.reference_tag} is also a unit's tag"
        )

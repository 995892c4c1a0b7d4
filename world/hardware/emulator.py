"""``bcsr emulate``: the hardware-in-the-loop rig, the pymunk model as the real robot.

It stands in for everything the bridge talks to, on loopback:

- **Units.** One emulated unit per subunit, a TCP client of the bridge's port for it,
  speaking the lab's packets: it takes ``<speed>_<mode>/`` commands, applies the
  mode to its simulated subunit, and sends ``acc``, ``rot`` (from the simulated
  heading) and ``dist`` at 20 Hz. As ``docs/hardware.md`` asks of the firmware, a unit
  that hears nothing for 0.5 s stops on its own.
- **Tracker.** With the robot file's ``tracker.source = "camera"``, a synthetic camera
  (``synthetic_camera``) draws every tag at its simulated pose, with noise and blur,
  and serves the frames as MJPEG at the file's ``tracker.url``; with ``"bus"``, it
  publishes the poses (with noise) on ``tracker/poses`` as an external tracker would.
- **Faults**, at rig times: drop a unit's link (and reconnect after a while), freeze a
  unit (silent, deaf), hide a tag, send garbage on a unit's link.
- **Truth.** ``--truth FILE`` writes every tick's true poses, ``--wire-log FILE``
  every packet each unit received, both as JSON lines with wall-clock stamps, so a
  test can measure the tracker's error and when all-off reached each wire.

The model steps in real time, one control period at a time, whatever the bridge does.
"""

import argparse
import json
import logging
import math
import selectors
import signal
import socket
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from bcsr.agents import protocol
from bcsr.agents.bus import BusOptions, configure_logging, open_session
from bcsr.world.hardware import config as robot_file
from bcsr.world.hardware import packets
from bcsr.world.hardware.synthetic_camera import MjpegServer, SyntheticCamera, View
from bcsr.world.scenario import build_simulation
from bcsr.world.scenario_arguments import add_world_arguments, scenario_from_arguments

log = logging.getLogger("bcsr.emulate")

UNIT_REPORT_HZ = 20.0
"""How often an emulated unit sends its IMU and range packet."""
UNIT_SILENCE_STOP_S = 0.5
"""An emulated unit that hears nothing this long stops (the firmware we ask for)."""
RECONNECT_S = 0.1
"""How often an emulated unit whose link is down tries to connect again."""
TRACKER_HZ = 5.0
"""How often the rig's tracker (camera or bus) gives poses: the lab's 5 Hz."""
BUS_TRACKER_NOISE = (0.002, math.radians(0.5))
"""The bus tracker's pose noise (m, rad), standard deviations."""


@dataclass
class Fault:
    """A scheduled fault on one unit, at rig time ``at_s``, for ``for_s`` seconds."""

    kind: str  # drop-link, freeze, hide-tag, garbage
    unit: int
    at_s: float
    for_s: float = math.inf


def fault_argument(kind: str):
    """Parse ``ID@SECONDS[:DURATION]`` into a fault of ``kind``."""

    def parse(text: str) -> Fault:
        what, _, when = text.partition("@")
        at, _, duration = when.partition(":")
        try:
            fault = Fault(
                kind, int(what), float(at), float(duration) if duration else math.inf
            )
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected ID@SECONDS[:DURATION], got {text!r}"
            ) from None
        if fault.unit < 0 or not fault.at_s >= 0 or not fault.for_s > 0:
            raise argparse.ArgumentTypeError(
                f"expected ID@SECONDS[:DURATION] with ID, SECONDS ≥ 0 and DURATION "
                f"> 0, got {text!r}"
            )
        return fault

    return parse


FUZZ_PER_REPORT = 10
"""Bad packets a unit sending garbage adds to each of its reports."""

_HOSTILE = (
    b"__import__('os').system('touch {marker}')",
    b"{'acc': __import__('os').system('touch {marker}'), 'rot': [0,0,0,1], 'dist': 1}",
    b'{"acc": [nan, 0, 0], "rot": [0, 0, 0, 1], "dist": 1}',
    b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 1], "dist": 1e400}',
    b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 1], "dist": 99999999999999999999}',
    b'{"acc": [1e30, 0, 0], "rot": [0, 0, 0, 1], "dist": 1}',
    b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 9], "dist": 1}',
    b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 1]}',
    b'{"acc": [0, 0, 0], "acc": [0, 0, 0], "dist": 1}',
    b'{"acc": [0, 0], "rot": [0, 0, 0, 1], "dist": 1}',
    b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 1], "dist": -5}',
    b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 1], "dist": 1, "x": 2}',
    b"aaaaaaaaaaaaaaaaaaaaaaaa_{'acc': [0, 0, 0], 'rot': [0, 0, 0, 1], 'dist': 1}",
    b"{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{{",
    b"",
    b"   ",
    "{'acc': [0, 0, 0], 'rot': [0, 0, 0, 1], 'dist': 1·}".encode(),
)
"""Bad packets of every kind the bridge must refuse (``{marker}``: a file, in the
bridge's working directory, that would exist if one were ever evaluated)."""


def fuzz_packets(
    rng: np.random.Generator, count: int, marker: str = "bcsr-evaluated"
) -> list[bytes]:
    """``count`` bad unit packets, each ``/``-terminated and within the length cap.

    Half are the hostile ones above (code, NaN, huge numbers, missing, doubled and
    unknown fields, empty), half random bytes; none holds a ``/`` of its own, so each
    is one packet to the bridge, and each is one the bridge must count as bad.
    """
    if "/" in marker:
        raise ValueError("the marker is a file name: a / would end the packet")
    hostile = [h.replace(b"{marker}", marker.encode()) for h in _HOSTILE]
    result = []
    for _ in range(count):
        if rng.random() < 0.5:
            packet = hostile[int(rng.integers(len(hostile)))]
        else:
            length = int(rng.integers(1, packets.MAX_PACKET_BYTES))
            packet = bytes(rng.integers(0, 256, length, dtype=np.uint8))
            packet = packet.replace(b"/", b"?")
            if packet.startswith(b"{") and packet.endswith(b"}"):
                packet = b"x" + packet  # never, by chance, a reading
        result.append(packet + packets.DELIMITER)
    return result


@dataclass
class EmulatedUnit:
    """One unit's firmware, as the rig plays it."""

    config: robot_file.UnitConfig
    connection: socket.socket | None = None
    framer: packets.Framer = field(default_factory=packets.Framer)
    mode: int = 0
    speed: int = 0
    heard_at: float = -math.inf
    next_connect_at: float = 0.0
    next_report_at: float = 0.0
    connect_started: bool = False
    garbled: bool = False  # its last report was garbage


class Rig:
    """The model behind emulated units and a tracker, stepped in real time."""

    def __init__(
        self,
        config: robot_file.RobotConfig,
        simulation,
        faults: list[Fault],
        truth_path: str | None = None,
        wire_log_path: str | None = None,
        session=None,
        seed: int = 0,
    ) -> None:
        self.config = config
        self.simulation = simulation
        self.faults = faults
        self.modes = config.modes
        self.units = [EmulatedUnit(u) for u in sorted(config.units, key=lambda u: u.id)]
        self.selector = selectors.DefaultSelector()
        self.running = True
        self.time_s = 0.0
        self.rng = np.random.default_rng([seed, 7])
        self.truth = open(truth_path, "w", buffering=1) if truth_path else None
        self.wire_log = open(wire_log_path, "w", buffering=1) if wire_log_path else None
        self.keys = protocol.Keys(config.robot)
        self.publisher = None
        self.camera = None
        self.server = None
        self.tracker_seq = 0
        self.bad_packets_sent = 0
        self.undelimited_sent = 0
        self.marker = "bcsr-evaluated"
        """A file that would exist if a packet were ever evaluated (garbage)."""
        if config.tracker.source == "bus":
            if session is None:
                raise ValueError("a bus tracker needs a zenoh session (--connect)")
            self.publisher = session.declare_publisher(self.keys.tracker_poses)
        else:
            self.camera = SyntheticCamera(
                view=_view_of(config.tracker), tag_size_m=config.tracker.tag_size_m
            )
            self.server = MjpegServer("127.0.0.1", _port_of(config.tracker.url))
        self._tracker_thread: threading.Thread | None = None
        self._latest_poses: dict[int, tuple[float, float, float]] | None = None
        self._poses_ready = threading.Condition()

    # ------------------------------------------------------------------ faults
    def _active(self, kind: str, unit: int) -> bool:
        return any(
            f.kind == kind
            and f.unit == unit
            and f.at_s <= self.time_s < f.at_s + f.for_s
            for f in self.faults
        )

    # ------------------------------------------------------------------ links
    def _connect(self, unit: EmulatedUnit, now: float) -> None:
        if unit.connection is not None or now < unit.next_connect_at:
            return
        if self._active("drop-link", unit.config.id):
            return
        unit.next_connect_at = now + RECONNECT_S
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        error = sock.connect_ex((self.config.host, unit.config.port))
        if error not in (0, 115, 36):  # 0, EINPROGRESS (Linux), EINPROGRESS (mac)
            sock.close()
            return
        unit.connection, unit.framer = sock, packets.Framer()
        self.selector.register(sock, selectors.EVENT_READ, unit)

    def _disconnect(self, unit: EmulatedUnit) -> None:
        if unit.connection is None:
            return
        self.selector.unregister(unit.connection)
        unit.connection.close()
        unit.connection = None
        unit.next_connect_at = time.monotonic() + RECONNECT_S

    def _receive(self, unit: EmulatedUnit) -> None:
        assert unit.connection is not None
        try:
            data = unit.connection.recv(4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._disconnect(unit)
            return
        if self._active("freeze", unit.config.id):
            return  # a frozen unit hears nothing
        try:
            frames = unit.framer.feed(data)
        except packets.FramingError:
            self._disconnect(unit)
            return
        for frame in frames:
            try:
                speed, mode = packets.parse_command(frame)
            except packets.PacketError:
                continue
            unit.speed, unit.mode, unit.heard_at = speed, mode, time.monotonic()
            if self.wire_log is not None:
                self.wire_log.write(
                    json.dumps(
                        {
                            "wall": time.time(),
                            "unit": unit.config.id,
                            "speed": speed,
                            "mode": mode,
                        }
                    )
                    + "\n"
                )

    def _report(self, unit: EmulatedUnit, now: float, heading_rad: float) -> None:
        if unit.connection is None or now < unit.next_report_at:
            return
        # On a fixed 20 Hz schedule (not "a period after this one"): a loop that
        # wakes a little late must not stretch every period.
        unit.next_report_at = max(
            unit.next_report_at + 1.0 / UNIT_REPORT_HZ, now - 1.0 / UNIT_REPORT_HZ
        )
        if self._active("freeze", unit.config.id):
            return
        # The IMU's yaw is the subunit's heading less its mount offset.
        yaw = heading_rad - math.radians(unit.config.heading_offset_deg)
        reading = packets.UnitReading(
            (0.0, 0.0, -1.0),
            (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)),
            300.0,
            f"{unit.config.id:02d}",
        )
        sends = [packets.encode_reading(reading)]
        if self._active("garbage", unit.config.id):
            # Bad packets around the good one: merged into one send, and split
            # across two, so the bridge's framing meets both.
            bad = fuzz_packets(self.rng, FUZZ_PER_REPORT, self.marker)
            stream = b"".join(bad[:5]) + sends[0] + b"".join(bad[5:])
            cut = int(self.rng.integers(1, len(stream)))
            sends = [stream[:cut], stream[cut:]]
            self.bad_packets_sent += len(bad)
            unit.garbled = True
        elif unit.garbled:
            # The garbage ends with 10 kB and no delimiter: the bridge must drop the
            # link (and count it); the unit connects again, as a real one would.
            unit.garbled = False
            self.undelimited_sent += 1
            sends = [b"z" * 10_000]
        for data in sends:
            try:
                unit.connection.sendall(data)
            except (BlockingIOError, InterruptedError):
                if len(sends) > 1:
                    self._disconnect(unit)  # half a stream sent: start it afresh
                return  # the bridge is not reading: a real unit's WiFi drops it too
            except OSError:
                self._disconnect(unit)
                return

    def _commands(self, now: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """η, pump and stop of every subunit from its unit's mode."""
        n = len(self.units)
        eta = np.zeros(n, dtype=np.int8)
        pumps = np.zeros(n, dtype=bool)
        stopped = np.ones(n, dtype=bool)
        for i, unit in enumerate(self.units):
            if unit.connection is None or now - unit.heard_at > UNIT_SILENCE_STOP_S:
                continue  # off: a unit with no word from the host stops on its own
            if unit.speed == 0 or unit.mode == self.modes.off:
                continue
            sign = unit.config.drive_sign
            if unit.mode == self.modes.forward:
                eta[i], stopped[i] = sign, False
            elif unit.mode == self.modes.backward:
                eta[i], stopped[i] = -sign, False
            elif unit.mode == self.modes.vibrate:
                stopped[i] = False
            elif unit.mode == self.modes.pump:
                pumps[i] = True  # pumping: its wheg and vibration motors are off
        return eta, pumps, stopped

    # ------------------------------------------------------------------ tracker
    def _tracked_poses(self) -> dict[int, tuple[float, float, float]]:
        positions, headings = self.simulation.recorded_poses()
        poses = {}
        for i, unit in enumerate(self.units):
            if self._active("hide-tag", unit.config.id):
                continue
            tag_heading = headings[i] - math.radians(unit.config.heading_offset_deg)
            poses[unit.config.tag] = (
                float(positions[i, 0]),
                float(positions[i, 1]),
                float(tag_heading),
            )
        return poses

    def _publish_poses(self, poses: dict[int, tuple[float, float, float]]) -> None:
        if self.publisher is not None:
            position_noise, heading_noise = BUS_TRACKER_NOISE
            tags = sorted(poses)
            noise = self.rng.normal(0.0, 1.0, (3, len(tags)))
            self.tracker_seq += 1
            message = protocol.TrackerPosesMessage(
                seq=self.tracker_seq,
                wall_time_s=time.time(),
                tags=tags,
                x_m=[
                    poses[t][0] + position_noise * noise[0, k]
                    for k, t in enumerate(tags)
                ],
                y_m=[
                    poses[t][1] + position_noise * noise[1, k]
                    for k, t in enumerate(tags)
                ],
                heading_rad=[
                    poses[t][2] + heading_noise * noise[2, k]
                    for k, t in enumerate(tags)
                ],
            )
            self.publisher.put(protocol.encode(message))
        else:
            # The camera draws and encodes off the rig's tick, on its own thread.
            with self._poses_ready:
                self._latest_poses = poses
                self._poses_ready.notify()

    def _camera_loop(self) -> None:
        assert self.camera is not None and self.server is not None
        while self.running:
            with self._poses_ready:
                self._poses_ready.wait_for(
                    lambda: self._latest_poses is not None or not self.running, 1.0
                )
                poses, self._latest_poses = self._latest_poses, None
            if poses is None:
                continue
            self.server.publish(self.camera.jpeg(self.camera.render(poses)))

    # ------------------------------------------------------------------ the loop
    def run(self, max_time_s: float) -> None:
        """Step the model in real time until stopped or ``max_time_s`` passes."""
        if self.camera is not None:
            self._tracker_thread = threading.Thread(
                target=self._camera_loop, name="bcsr-rig-camera", daemon=True
            )
            self._tracker_thread.start()
        period = self.simulation.control_period_s
        started = time.monotonic()
        next_tick = started
        next_track = started
        ticks = 0
        while self.running and self.time_s < max_time_s:
            now = time.monotonic()
            for unit in self.units:
                if self._active("drop-link", unit.config.id):
                    self._disconnect(unit)
                else:
                    self._connect(unit, now)
            if now >= next_tick:
                eta, pumps, stopped = self._commands(now)
                self.simulation.step(eta, pumps, stopped)
                ticks += 1
                self.time_s = ticks * period
                next_tick += period
                if now > next_tick + period:
                    next_tick = now  # fell behind: do not try to catch up
                self._write_truth()
            if now >= next_track:
                self._publish_poses(self._tracked_poses())
                next_track += 1.0 / TRACKER_HZ
            headings = self.simulation.recorded_poses()[1]
            for i, unit in enumerate(self.units):
                self._report(unit, now, float(headings[i]))
            next_report = min(
                (u.next_report_at for u in self.units if u.connection is not None),
                default=next_tick,
            )
            wait = max(0.0, min(next_tick, next_track, next_report) - time.monotonic())
            for key, _ in self.selector.select(min(wait, 1.0 / UNIT_REPORT_HZ)):
                self._receive(key.data)

    def _write_truth(self) -> None:
        if self.truth is None:
            return
        positions, headings = self.simulation.recorded_poses()
        self.truth.write(
            json.dumps(
                {
                    "wall": time.time(),
                    "t": self.time_s,
                    "x": positions[:, 0].tolist(),
                    "y": positions[:, 1].tolist(),
                    "th": headings.tolist(),
                    "jam": self.simulation.jam_level,
                }
            )
            + "\n"
        )

    def close(self) -> None:
        """Close every link, the camera and the logs."""
        self.running = False
        with self._poses_ready:
            self._poses_ready.notify_all()
        for unit in self.units:
            self._disconnect(unit)
        self.selector.close()
        if self.server is not None:
            self.server.close()
        for handle in (self.truth, self.wire_log):
            if handle is not None:
                handle.close()


def _port_of(url: str) -> int:
    """The port of the rig camera's ``http://127.0.0.1:PORT/...`` URL."""
    try:
        host_port = url.split("//", 1)[1].split("/", 1)[0]
        host, _, port = host_port.rpartition(":")
        if host not in ("127.0.0.1", "localhost"):
            raise ValueError
        return int(port)
    except (IndexError, ValueError):
        raise robot_file.ConfigError(
            f"the rig serves its camera on loopback: tracker.url must be "
            f"http://127.0.0.1:PORT/stream.mjpg, got {url!r}"
        ) from None


def _view_of(tracker: robot_file.TrackerConfig) -> View:
    """The camera view whose homography the robot file gives (the rig's own)."""
    view = View()
    if tracker.homography is None:
        raise robot_file.ConfigError(
            "the rig's camera needs tracker.homography (bcsr emulate --write-robot "
            "writes one)"
        )
    h = np.asarray(tracker.homography)
    return replace(view, pixels_per_m=1.0 / h[0, 0], left_m=h[0, 2], top_m=h[1, 2])


def rig_robot_file(
    ports: Sequence[int], camera_port: int | None, robot: str = "robot"
) -> str:
    """A robot file for the rig on loopback, unit i on ``ports[i]`` (``--write-robot``).

    ``camera_port`` None: poses on the bus instead of from the synthetic camera.
    """
    lines = [
        "# A robot file for the hardware-in-the-loop rig (bcsr emulate), on loopback.",
        "# docs/hardware.md explains every key.",
        f'robot = "{robot}"',
        'host = "127.0.0.1"',
        "",
        "[tracker]",
    ]
    if camera_port is None:
        lines += ['source = "bus"']
    else:
        homography = View().homography()
        lines += [
            'source = "camera"',
            f'url = "http://127.0.0.1:{camera_port}/stream.mjpg"',
            "reference_tag = 0",
            "tag_size_m = 0.05",
            f"homography = {json.dumps(homography)}",
        ]
    for i, port in enumerate(ports):
        lines += [
            "",
            "[[units]]",
            f"id = {i}",
            f"port = {port}",
            f"tag = {i + 1}",
            f"address = {json.dumps('127.0.0.1')}",
        ]
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of ``bcsr emulate``."""
    parser = argparse.ArgumentParser(
        prog="bcsr emulate",
        description="Run the pymunk model as the real robot for bcsr bridge: one "
        "emulated unit per subunit on the unit ports, and a synthetic camera or a "
        "bus tracker, all on loopback.",
    )
    parser.add_argument(
        "--robot",
        metavar="FILE.toml",
        help="the robot file the bridge uses (docs/hardware.md)",
    )
    parser.add_argument(
        "--write-robot",
        metavar="FILE.toml",
        help="write a robot file for the rig (loopback ports from --first-port, "
        "--subunits units, a camera tracker unless --bus-tracker) and exit",
    )
    parser.add_argument(
        "--first-port",
        type=int,
        default=robot_file.FIRST_UNIT_PORT,
        help="with --write-robot: unit i's port is this + i (default: %(default)s)",
    )
    parser.add_argument(
        "--camera-port",
        type=int,
        default=8090,
        help="with --write-robot: the synthetic camera's port (default: %(default)s)",
    )
    parser.add_argument(
        "--bus-tracker",
        action="store_true",
        help="with --write-robot: poses on the bus instead of a camera",
    )
    add_world_arguments(parser)
    faults = parser.add_argument_group("faults (rig seconds)")
    for kind, what in (
        ("drop-link", "close the unit's link, and keep it closed for DURATION"),
        ("freeze", "the unit neither sends nor hears, for DURATION"),
        ("hide-tag", "the unit's tag is out of view, for DURATION"),
        (
            "garbage",
            "the unit sends 10 bad packets around each report for DURATION, then "
            "10 kB without a delimiter",
        ),
    ):
        faults.add_argument(
            f"--{kind}",
            type=fault_argument(kind),
            action="append",
            default=[],
            metavar="ID@SECONDS[:DURATION]",
            help=f"{what} (default: for good)",
        )
    out = parser.add_argument_group("output")
    out.add_argument("--truth", metavar="FILE", help="true poses, JSON lines")
    out.add_argument(
        "--wire-log", metavar="FILE", help="every packet a unit received, JSON lines"
    )
    out.add_argument(
        "--stats",
        metavar="FILE",
        help="at the end, the rig's counts as JSON (bad packets sent, rig time)",
    )
    bus = parser.add_argument_group("bus (a bus tracker only)")
    bus.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="where the bridge's bus listens (default: tcp/127.0.0.1:7447)",
    )
    bus.add_argument(
        "--credentials",
        metavar="FILE",
        help="the tracker role's credentials (bcsr keys), for a secure bus",
    )
    parser.add_argument(
        "--log-level", default="WARNING", choices=("DEBUG", "INFO", "WARNING", "ERROR")
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bcsr emulate`` with ``argv``; return the process exit status."""
    parser = build_parser()
    arguments = parser.parse_args(argv)
    configure_logging(arguments, "emulate")
    if arguments.write_robot:
        if not 1 <= arguments.first_port <= 65535 - arguments.subunits:
            parser.error(f"--first-port {arguments.first_port} leaves no room")
        text = rig_robot_file(
            range(arguments.first_port, arguments.first_port + arguments.subunits),
            None if arguments.bus_tracker else arguments.camera_port,
        )
        Path(arguments.write_robot).write_text(text)
        print(f"wrote {arguments.write_robot}", file=sys.stderr)
        return 0
    if not arguments.robot:
        parser.error("--robot FILE.toml is needed (or --write-robot FILE.toml)")
    try:
        config = robot_file.load(arguments.robot)
        arguments.subunits = config.subunit_count
        options = scenario_from_arguments(arguments)
        simulation = build_simulation(options)
    except ValueError as error:
        parser.error(str(error))
    faults = [
        f
        for kind in ("drop_link", "freeze", "hide_tag", "garbage")
        for f in getattr(arguments, kind)
    ]
    bad = sorted({f.unit for f in faults if f.unit >= config.subunit_count})
    if bad:
        parser.error(
            f"faults name units {bad}, beyond the robot's {config.subunit_count}"
        )
    session = None
    if config.tracker.source == "bus":
        try:
            session = open_session(
                BusOptions(
                    connect=tuple(arguments.connect),
                    robot=config.robot,
                    credentials_file=arguments.credentials,
                ),
                give_up_after_s=30.0,
            )
        except (ValueError, ConnectionError) as error:
            parser.error(str(error))
    try:
        rig = Rig(
            config,
            simulation,
            faults,
            arguments.truth,
            arguments.wire_log,
            session,
            seed=options.seed or 0,
        )
    except (ValueError, OSError) as error:
        parser.error(str(error))

    def stop(signum: int, frame: object) -> None:
        rig.running = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    try:
        rig.run(options.max_time_s)
    finally:
        rig.close()
        if session is not None:
            session.close()
        if arguments.stats:
            Path(arguments.stats).write_text(
                json.dumps(
                    {
                        "bad_packets_sent": rig.bad_packets_sent,
                        "undelimited_sent": rig.undelimited_sent,
                        "time_s": rig.time_s,
                    }
                )
                + "\n"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())

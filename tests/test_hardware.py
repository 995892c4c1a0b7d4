"""The hardware bridge's parts, each against the real thing: packets, robot files,
TCP links to units, the plant's failures, the tracker's calibration and detector.

The end-to-end runs (the bridge against the rig, with faults and fuzz) are in
``test_hardware_loop.py``.
"""

import math
import socket
import time
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bcsr.world.hardware import config as robot_file
from bcsr.world.hardware import packets
from bcsr.world.hardware.emulator import fuzz_packets, rig_robot_file
from bcsr.world.hardware.plant import LINK_DOWN, NOT_TRACKED, HardwarePlant
from bcsr.world.hardware.synthetic_camera import SyntheticCamera, View
from bcsr.world.hardware.tracker import FloorCalibration, TagPose
from bcsr.world.hardware.units import UnitLinks

PATIENCE_S = 10.0


# ------------------------------------------------------------------ packets
def test_a_reading_round_trips_in_the_labs_format() -> None:
    reading = packets.UnitReading((0.0, 0.1, -1.0), (0.0, 0.0, 0.6, 0.8), 312.5, "07")
    wire = packets.encode_reading(reading)
    assert wire.startswith(b'07_{"acc": [') and wire.endswith(b"}/")
    assert packets.parse_reading(wire[:-1]) == reading
    assert packets.parse_reading(wire[:-1]).yaw_rad == pytest.approx(
        2 * math.atan2(0.6, 0.8)
    )


def test_the_labs_python_literal_spelling_is_read_too() -> None:
    reading = packets.parse_reading(
        b"{'acc': [0.0, 0.0, -1.0], 'rot': [0.0, 0.0, 0.0, 1.0], 'dist': 300}"
    )
    assert reading.distance_mm == 300.0 and reading.orientation_xyzw[3] == 1.0


@pytest.mark.parametrize(
    "packet",
    [
        b"__import__('os').system('touch bcsr-evaluated')",
        b"{'acc': __import__('os').getcwd(), 'rot': [0,0,0,1], 'dist': 1}",
        b'{"acc": [nan, 0, 0], "rot": [0, 0, 0, 1], "dist": 1}',
        b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 1], "dist": 1e400}',
        b'{"acc": [1e30, 0, 0], "rot": [0, 0, 0, 1], "dist": 1}',
        b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 2], "dist": 1}',
        b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 1]}',
        b'{"acc": [0, 0, 0], "acc": [0, 0, 0], "dist": 1}',
        b'{"acc": [0, 0], "rot": [0, 0, 0, 1], "dist": 1}',
        b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 1], "dist": -1}',
        b'{"acc": [0, 0, 0], "rot": [0, 0, 0, 1], "dist": 1, "x": 2}',
        b"{'acc': [0, 0, 0], 'rot': [0, 0, 0, 1], 'dist': 1}" + b" " * 250,
        "{'acc': [0, 0, 0], 'rot': [0, 0, 0, 1], 'dist': 1·}".encode(),
        b"",
        b"   ",
    ],
)
def test_a_bad_packet_is_refused_with_a_reason(packet: bytes) -> None:
    with pytest.raises(packets.PacketError):
        packets.parse_reading(packet)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_any_bytes_parse_or_are_refused_never_anything_else(data: bytes) -> None:
    try:
        packets.parse_reading(data)
    except packets.PacketError:
        pass


def test_every_fuzz_packet_the_rig_sends_is_one_bad_packet() -> None:
    bad = fuzz_packets(np.random.default_rng(3), 2000)
    framed = packets.Framer().feed(b"".join(bad))
    assert len(framed) == 2000
    for packet in framed:
        with pytest.raises(packets.PacketError):
            packets.parse_reading(packet)


def test_the_framer_joins_split_packets_and_splits_merged_ones() -> None:
    one = packets.encode_reading(packets.UnitReading((0, 0, -1), (0, 0, 0, 1), 10.0))
    framer = packets.Framer()
    assert framer.feed(one[:7]) == []
    assert framer.feed(one[7:] + one + one[:3]) == [one[:-1], one[:-1]]
    assert framer.feed(one[3:]) == [one[:-1]]


@pytest.mark.parametrize("stream", [b"x" * 10_000, b"y" * 300 + b"/"])
def test_the_framer_refuses_a_stream_past_its_cap(stream: bytes) -> None:
    with pytest.raises(packets.FramingError):
        packets.Framer().feed(stream)


def test_commands_have_the_labs_grammar() -> None:
    assert packets.encode_command(255, -1) == b"255_-1/"
    assert packets.parse_command(b"0_0") == (0, 0)
    for bad in (256, -1, 1.5):
        with pytest.raises(ValueError):
            packets.encode_command(bad, 1)  # type: ignore[arg-type]


# ------------------------------------------------------------------ robot files
def _write(tmp_path, text: str):
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


def test_the_rigs_robot_file_loads(tmp_path) -> None:
    config = robot_file.load(_write(tmp_path, rig_robot_file([21000, 21001], 21002)))
    assert config.subunit_count == 2
    assert [u.port for u in config.units] == [21000, 21001]
    assert config.tracker.source == "camera" and config.tracker.homography is not None
    assert config.modes.forward == 1 and config.rates.command_hz == 20.0


UNIT = "[[units]]\nid = 0\ntag = 1\n"


@pytest.mark.parametrize(
    ("text", "names"),
    [
        (UNIT + "colour = 3\n", "units[0].colour"),
        ("[[units]]\nid = 0\n", "units[0].tag is missing"),
        (UNIT + "[[units]]\nid = 1\ntag = 1\n", "share a tag"),
        (UNIT + "[[units]]\nid = 2\ntag = 2\n", "unit ids must be 0..1"),
        (UNIT + "drive_sign = 0\n", "drive_sign"),
        (UNIT + "port = 70000\n", "port"),
        (UNIT + 'address = "lab-pc"\n', "address"),
        ('robot = "a b"\n' + UNIT, "robot name"),
        (UNIT + "[modes]\nvibrate = 1\n", "five different codes"),
        (UNIT + '[tracker]\nsource = "camera"\n', "tracker.url"),
        (UNIT + "[tracker]\nreference_tag = 1\n", "reference_tag 1"),
        (UNIT + "[rates]\ncommand_hz = 50\n", "rates.command_hz"),
        ("units = [", "not TOML"),
    ],
)
def test_a_bad_robot_file_names_what_is_wrong(tmp_path, text: str, names: str) -> None:
    with pytest.raises(robot_file.ConfigError, match=names.replace("[", r"\[")):
        robot_file.load(_write(tmp_path, text))


def test_a_missing_robot_file_is_a_clear_error(tmp_path) -> None:
    with pytest.raises(robot_file.ConfigError, match="cannot read"):
        robot_file.load(tmp_path / "absent.toml")


# ------------------------------------------------------------------ unit links
def _free_ports(count: int) -> list[int]:
    sockets = [socket.socket() for _ in range(count)]
    for s in sockets:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in sockets]
    for s in sockets:
        s.close()
    return ports


def _links(tmp_path, count: int = 2, address: str | None = None) -> UnitLinks:
    text = rig_robot_file(_free_ports(count), None)
    if address is not None:
        text = text.replace('address = "127.0.0.1"', f'address = "{address}"')
    links = UnitLinks(robot_file.load(_write(tmp_path, text)))
    links.start()
    return links


class _Unit:
    """A unit's side of a link: a real TCP client on loopback."""

    def __init__(self, links: UnitLinks, unit_id: int, source: str = "127.0.0.1"):
        self.socket = socket.create_connection(
            ("127.0.0.1", links.config.units[unit_id].port),
            timeout=PATIENCE_S,
            source_address=(source, 0),
        )
        self.framer = packets.Framer()
        self.received: list[tuple[int, int]] = []

    def report(self) -> None:
        self.socket.sendall(
            packets.encode_reading(packets.UnitReading((0, 0, -1), (0, 0, 0, 1), 9.0))
        )

    def read_until(self, predicate) -> None:
        deadline = time.monotonic() + PATIENCE_S
        while not predicate(self.received):
            assert time.monotonic() < deadline, self.received
            data = self.socket.recv(4096)
            assert data, "the bridge closed the link"
            self.received += [packets.parse_command(p) for p in self.framer.feed(data)]


def _wait(condition, what: str) -> None:
    deadline = time.monotonic() + PATIENCE_S
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.005)  # polling the links' state, not waiting for a process


def test_a_link_is_up_once_its_unit_reports_and_the_command_reaches_it(tmp_path):
    links = _links(tmp_path)
    try:
        unit = _Unit(links, 1)
        unit.report()
        _wait(lambda: links.link_up(1), "link 1 up")
        assert not links.link_up(0)
        links.command(1, 255, 1)
        unit.read_until(lambda got: (255, 1) in got)
        assert links.reading(1).distance_mm == 9.0
    finally:
        links.close()


def test_commands_never_exceed_the_rate_and_reversals_pass_through_off(tmp_path):
    links = _links(tmp_path)
    try:
        unit = _Unit(links, 0)
        for _ in range(30):  # a burst: latest wins, and the rate holds
            links.command(0, 255, 1)
            links.command(0, 200, 3)
        links.command(0, 255, 1)
        unit.read_until(lambda got: got and got[-1] == (255, 1))
        links.command(0, 255, -1)
        unit.read_until(lambda got: got[-1] == (255, -1))
        sent = links.sent_log(0)
        gaps = np.diff([t for t, _, _ in sent])
        assert gaps.min() >= links.period_s * 0.999
        modes = [m for _, _, m in sent]
        reversal = modes.index(-1)
        assert modes[reversal - 1] == 0  # one off packet between forward and backward
        assert len(sent) < 30  # the burst did not pass through one by one
    finally:
        links.close()


def test_a_stalled_unit_gets_nothing_stale_and_never_blocks_the_others(tmp_path):
    links = _links(tmp_path)
    try:
        stalled = socket.socket()
        stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1)  # a tiny window
        stalled.connect(("127.0.0.1", links.config.units[0].port))
        healthy = _Unit(links, 1)
        speed = 0
        while links.counters().sends_dropped == 0:  # it never reads: its window shuts
            speed = speed % 255 + 1
            links.command(0, speed, 3)
            links.command(1, speed, 3)
            healthy.read_until(lambda got, s=speed: (s, 3) in got)
        issued = speed
        for mode in range(4, 24):  # 20 more while it is stalled: none queue up
            links.command(0, 1, mode)
            links.command(1, 1, mode)
            healthy.read_until(lambda got, m=mode: (1, m) in got)
            issued += 1
        # When it reads again, what is queued for it ends with its latest command.
        links.command(0, 0, 1)
        unit = _Unit.__new__(_Unit)
        unit.socket, unit.framer, unit.received = stalled, packets.Framer(), []
        unit.read_until(lambda got: got[-1:] == [(0, 1)])
        assert len(unit.received) < issued - 10  # the ones it missed were dropped
    finally:
        links.close()


def test_a_stream_without_a_delimiter_drops_the_link_and_is_counted(tmp_path):
    links = _links(tmp_path)
    try:
        unit = _Unit(links, 0)
        unit.report()
        _wait(lambda: links.link_up(0), "link up")
        unit.socket.sendall(b"z" * 10_000)
        _wait(lambda: not links.link_up(0), "link dropped")
        assert links.counters().framing_drops == 1
        again = _Unit(links, 0)  # a unit that reconnects is taken back
        again.report()
        _wait(lambda: links.link_up(0), "link up again")
    finally:
        links.close()


def test_bad_packets_are_counted_and_the_link_stays_up(tmp_path):
    links = _links(tmp_path)
    try:
        unit = _Unit(links, 0)
        bad = fuzz_packets(np.random.default_rng(1), 200)
        unit.socket.sendall(b"".join(bad))
        unit.report()
        _wait(lambda: links.counters().packets_received == 1, "the good packet")
        assert links.counters().bad_packets == 200
        assert links.link_up(0)
    finally:
        links.close()


def test_a_connection_from_another_address_is_refused(tmp_path):
    links = _links(tmp_path, address="127.0.0.1")
    try:
        intruder = _Unit(links, 0, source="127.0.0.2")
        _wait(lambda: links.counters().refused_connections == 1, "refusal")
        assert intruder.socket.recv(10) == b""  # closed by the bridge
    finally:
        links.close()


def test_closing_sends_all_off_to_every_unit_repeatedly(tmp_path):
    links = _links(tmp_path)
    units = [_Unit(links, i) for i in range(2)]
    for i in range(2):
        links.command(i, 255, 1)
        units[i].read_until(lambda got: (255, 1) in got)
    links.close()
    for unit in units:
        unit.read_until(lambda got: got[-5:] == [(0, 0)] * 5)


def test_all_off_reaches_a_unit_that_is_behind_with_its_reading(tmp_path):
    links = _links(tmp_path, count=1)
    slow = socket.socket()
    slow.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1)  # a tiny window
    slow.connect(("127.0.0.1", links.config.units[0].port))
    speed = 0
    while links.counters().sends_dropped == 0:  # it reads nothing: bytes wait unread
        speed = speed % 255 + 1
        links.command(0, speed, 3)
        _wait(
            lambda s=speed: (
                links.counters().sends_dropped > 0
                or [(v, m) for _, v, m in links.sent_log(0)[-1:]] == [(s, 3)]
            ),
            "the command sent or dropped",
        )
    links.close()  # "latest wins" would drop these too; the last word must arrive
    unit = _Unit.__new__(_Unit)
    unit.socket, unit.framer, unit.received = slow, packets.Framer(), []
    unit.read_until(lambda got: got[-5:] == [(0, 0)] * 5)


# ------------------------------------------------------------------ the plant
class _Tracker:
    """Tag poses a test sets (the plant's source interface, not a library)."""

    dropped = 0

    def __init__(self) -> None:
        self.tags: dict[int, TagPose] = {}

    def see(self, tag: int, x: float, y: float, heading: float) -> None:
        self.tags[tag] = TagPose(x, y, heading, time.time(), time.monotonic())

    def poses(self) -> dict[int, TagPose]:
        return dict(self.tags)

    def close(self) -> None:
        pass


def _plant(tmp_path):
    text = rig_robot_file(_free_ports(2), None)
    text = text.replace(
        "id = 1\n", "id = 1\nheading_offset_deg = 90.0\ndrive_sign = -1\n"
    )
    text += "\n[rates]\ntag_timeout_s = 0.3\n"
    config = robot_file.load(_write(tmp_path, text))
    links = UnitLinks(config)
    links.start()
    tracker = _Tracker()
    return HardwarePlant(config, links, tracker), tracker


def test_the_plant_fails_units_for_their_own_reasons_and_brings_them_back(tmp_path):
    plant, tracker = _plant(tmp_path)
    try:
        assert plant.failed.all() and plant.take_events() == []  # not yet: no news
        units = [_Unit(plant.links, i) for i in range(2)]
        for unit in units:
            unit.report()
        tracker.see(1, 0.5, 0.0, 0.0)
        tracker.see(2, 0.0, 0.5, 0.0)
        _wait(lambda: not plant.failed.any() or plant.refresh(), "both up")
        positions, headings = plant.poses()
        assert positions[1] == pytest.approx([0.0, 0.5])
        assert headings == pytest.approx([0.0, math.pi / 2])  # the mount offset
        plant.take_events()
        units[0].socket.close()  # unit 0's link drops
        _wait(lambda: plant.failed[0] or plant.refresh(), "unit 0 failed")
        assert ("failed", 0, LINK_DOWN) in plant.take_events()
        # unit 1's tag goes unseen: it ages, then the subunit fails "not tracked"
        _wait(lambda: plant.failed[1] or units[1].report() or plant.refresh(), "1")
        assert ("failed", 1, NOT_TRACKED) in plant.take_events()
        assert plant.pose_ages_s()[1] > 0.3
        tracker.see(2, 0.0, 0.6, 0.0)
        _wait(lambda: not plant.failed[1] or units[1].report() or plant.refresh(), "")
        assert [e[:2] for e in plant.take_events()] == [("rejoined", 1)]
    finally:
        plant.close()


def test_the_plant_maps_eta_and_pumps_through_the_mode_table(tmp_path):
    plant, tracker = _plant(tmp_path)
    try:
        units = [_Unit(plant.links, i) for i in range(2)]
        for unit in units:
            unit.report()
        tracker.see(1, 0.5, 0.0, 0.0)
        tracker.see(2, 0.0, 0.5, 0.0)
        _wait(lambda: not plant.failed.any() or plant.refresh(), "both up")
        plant.command_arrived(0, 1, False, False)
        plant.command_arrived(1, 1, False, False)  # drive sign −1: backward
        units[0].read_until(lambda got: got[-1:] == [(255, 1)])
        units[1].read_until(lambda got: got[-1:] == [(255, -1)])
        plant.command_arrived(0, 0, False, False)
        units[0].read_until(lambda got: got[-1:] == [(255, 3)])  # vibrate
        plant.command_arrived(0, 1, True, False)  # pump first, until jammed
        units[0].read_until(lambda got: got[-1:] == [(255, 2)])
        for _ in range(60):  # 6 s of pumping with both pumps: the estimate reaches 1
            plant.step(np.array([1, 1]), np.array([True, True]))
        assert plant.jam_level == 1.0 and plant.jam_estimated
        units[0].read_until(lambda got: got[-1:] == [(255, 1)])
        plant.command_arrived(0, 1, False, True)  # a safe stop: off
        units[0].read_until(lambda got: got[-1:] == [(0, 0)])
        plant.command_arrived(0, 1, False, False)
        units[0].read_until(lambda got: got[-1:] == [(255, 1)])
        # A stale command (the tick loop's watchdog stops the subunit): off.
        plant.step(np.array([1, 1]), np.array([False, False]), np.array([True, False]))
        units[0].read_until(lambda got: got[-1:] == [(0, 0)])
        plant.fail([1])  # its agent left: off at once
        units[1].read_until(lambda got: got[-1:] == [(0, 0)])
    finally:
        plant.close()


# ------------------------------------------------------------------ the tracker
@dataclass
class _Detection:
    """What pupil-apriltags returns for a tag, as plain data."""

    tag_id: int
    pose_R: np.ndarray
    pose_t: np.ndarray
    corners: np.ndarray | None = None


def _pose(yaw: float, x: float, y: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]), np.array([[x], [y], [z]])


def test_the_floor_is_the_reference_tags_frame() -> None:
    """Camera 1.5 m above, the reference tag turned 30°: poses are relative to it."""
    calibration = FloorCalibration(
        robot_file.TrackerConfig(
            source="camera", url="0", camera_matrix=(1000, 1000, 960, 540)
        )
    )
    reference = _Detection(0, *_pose(math.radians(30), 0.2, 0.1, 1.5))
    # A tag 0.3 m along the reference's x axis and 0.1 m along its y, turned 50° more.
    a = math.radians(30)
    x = 0.2 + 0.3 * math.cos(a) - 0.1 * math.sin(a)
    y = 0.1 + 0.3 * math.sin(a) + 0.1 * math.cos(a)
    tag = _Detection(5, *_pose(math.radians(80), x, y, 1.5))
    poses = calibration.floor_poses([reference, tag])
    assert poses[5] == pytest.approx((0.3, 0.1, math.radians(50)))
    assert calibration.floor_poses([tag]) is None  # no reference, no floor


def test_the_real_detector_finds_the_synthetic_cameras_tags_within_millimetres():
    pupil_apriltags = pytest.importorskip("pupil_apriltags")
    camera = SyntheticCamera(seed=5)
    rng = np.random.default_rng(5)
    truth = {
        tag: (rng.uniform(-0.5, 2.0), rng.uniform(-0.6, 0.6), rng.uniform(-3.1, 3.1))
        for tag in range(1, 13)
    }
    image = camera.render(truth)
    detections = pupil_apriltags.Detector(families="tag36h11").detect(image)
    view = View()
    calibration = FloorCalibration(
        robot_file.TrackerConfig(
            source="camera",
            url="0",
            homography=tuple(tuple(row) for row in view.homography()),
        )
    )
    found = calibration.floor_poses(detections)
    assert sorted(found) == sorted(truth)
    for tag, (x, y, heading) in truth.items():
        fx, fy, fh = found[tag]
        assert math.hypot(fx - x, fy - y) < 0.005
        assert abs(math.remainder(fh - heading, 2 * math.pi)) < math.radians(1.0)

"""``bcsr bench hardware``: the hardware bridge closed round the rig, measured.

One realtime run on loopback: ``bcsr emulate`` plays the robot (the pymunk model,
12 emulated units on TCP, the synthetic camera), and ``bcsr launch --plant hardware``
runs the bridge, the coordinator and 12 agents against it, tracking with alignment.
Figures:

- the tracker's pose error against the rig's truth, p95, position and heading: each
  frame's pose against where the model had the subunit when the image was read
  (the frame's stamp less the pose's age; the age is reported too);
- command latency, p50 and p99, from an agent publishing a command to the unit's
  socket receiving it: a second run in which this process plays agent 0 and notes
  when it publishes (``probe_latencies``);
- from a state frame (stamped as it is published) to the unit's socket receiving a
  changed packet, over the first run: the agents' decisions included;
- the end point against ``bcsr sim`` with the same seed.

The functions measuring these are the tests' too (``tests/test_hardware_loop.py``).
"""

import json
import math
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bcsr.agents import access
from bcsr.launch.goals import Goals, report
from bcsr.launch.processes import ProcessGroup, python_module
from bcsr.world.hardware.emulator import rig_robot_file
from bcsr.world.runtime.recording import read_records

GOALS: Goals = {
    "reached": (">=", 1.0),
    "pose_error_p95_mm": ("<=", 10.0),
    "heading_error_p95_deg": ("<=", 3.0),
    "command_latency_p99_ms": ("<=", 20.0),
    "end_point_vs_sim_cm": ("<=", 10.0),
}
"""What issue #13 asks for."""

LAUNCH_TIMEOUT_S = 600.0


def free_ports(count: int) -> list[int]:
    """``count`` TCP ports on 127.0.0.1 that nothing listens on now."""
    sockets = []
    try:
        for _ in range(count):
            probe = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            probe.bind(("127.0.0.1", 0))
            sockets.append(probe)
        return [probe.getsockname()[1] for probe in sockets]
    finally:
        for probe in sockets:
            probe.close()


def _rig_argv(robot: Path, seed: int, *flags: str) -> list[str]:
    """``bcsr emulate`` playing the robot of ``robot`` (its file) from ``seed``."""
    return python_module(
        "bcsr.world.hardware.emulator",
        "--robot",
        str(robot),
        "--seed",
        str(seed),
        *flags,
    )


def _launch_argv(robot: Path, endpoint: str, keys: Path, *flags: str) -> list[str]:
    """``bcsr launch --plant hardware`` on the rig's robot file, secure, as JSON."""
    return [
        sys.executable,
        "-m",
        "bcsr.launch",
        "launch",
        "--plant",
        "hardware",
        "--robot",
        str(robot),
        "--listen",
        endpoint,
        "--keys",
        str(keys),
        *flags,
        "--json",
    ]


@dataclass
class LoopRun:
    """What one closed-loop run left behind."""

    summary: dict
    folder: Path
    robot_file: Path
    truth: Path
    wire_log: Path
    stats: Path
    returncode: int
    stderr: str

    @property
    def recording(self) -> Path:
        """The bridge's recording."""
        return self.folder / "run" / "run.msgpack"


def closed_loop(
    folder: Path,
    seed: int = 0,
    camera: bool = True,
    subunits: int = 12,
    emulator_flags: tuple[str, ...] = (),
    launch_flags: tuple[str, ...] = ("--align",),
) -> LoopRun:
    """The rig and ``bcsr launch --plant hardware`` against it, run to the end."""
    folder.mkdir(parents=True, exist_ok=True)
    ports = free_ports(subunits + 2)
    robot = folder / "robot.toml"
    robot.write_text(rig_robot_file(ports[:subunits], ports[-1] if camera else None))
    endpoint = f"tcp/127.0.0.1:{ports[-2]}"
    # A secure launch, with credentials made here so that the rig's tracker has its.
    credentials = access.generate("robot", subunits, folder / "keys")
    rig = ProcessGroup(folder / "rig-logs")
    truth, wire_log, stats = (
        folder / "truth.jsonl",
        folder / "wire.jsonl",
        folder / "rig.json",
    )
    rig.start(
        "emulate",
        _rig_argv(
            robot,
            seed,
            "--truth",
            str(truth),
            "--wire-log",
            str(wire_log),
            "--stats",
            str(stats),
            "--connect",
            endpoint,
            "--credentials",
            str(credentials[access.TRACKER]),
            "--max-time",
            str(LAUNCH_TIMEOUT_S),
            *emulator_flags,
        ),
    )
    try:
        result = subprocess.run(
            _launch_argv(
                robot,
                endpoint,
                folder / "keys",
                "--seed",
                str(seed),
                *launch_flags,
                "--out",
                str(folder / "run"),
            ),
            capture_output=True,
            text=True,
            timeout=LAUNCH_TIMEOUT_S,
            cwd=folder,
        )
    finally:
        rig.stop_all()  # SIGTERM: the rig writes its stats and closes its logs
    summary = json.loads(result.stdout) if result.returncode == 0 else {}
    return LoopRun(
        summary, folder, robot, truth, wire_log, stats, result.returncode, result.stderr
    )


def _truth(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    lines = [json.loads(line) for line in path.read_text().splitlines() if line]
    wall = np.array([line["wall"] for line in lines])
    x = np.array([line["x"] for line in lines])
    y = np.array([line["y"] for line in lines])
    heading = np.unwrap(np.array([line["th"] for line in lines]), axis=0)
    return wall, x, y, heading


def frames(recording: Path) -> list[dict]:
    """The recording's state frames."""
    return [r for r in read_records(recording) if r.get("kind") == "frame"]


def pose_errors(recording: Path, truth: Path) -> tuple[np.ndarray, np.ndarray]:
    """Every tracked pose's position (m) and heading (rad) error against the truth.

    A pose is compared with the model's at the time its image was read (the frame's
    wall stamp less the pose's age); failed subunits' poses are left out.
    """
    wall, x, y, heading = _truth(truth)
    position_errors, heading_errors = [], []
    for frame in frames(recording):
        if frame.get("wall") is None or frame.get("age") is None:
            continue
        for i in range(len(frame["x"])):
            if i in frame["failed"]:
                continue
            at = frame["wall"] - frame["age"][i]
            if not wall[0] <= at <= wall[-1]:
                continue
            true_x = np.interp(at, wall, x[:, i])
            true_y = np.interp(at, wall, y[:, i])
            true_heading = np.interp(at, wall, heading[:, i])
            position_errors.append(
                math.hypot(frame["x"][i] - true_x, frame["y"][i] - true_y)
            )
            heading_errors.append(
                abs(math.remainder(frame["th"][i] - true_heading, 2 * math.pi))
            )
    return np.array(position_errors), np.array(heading_errors)


def command_latencies(recording: Path, wire_log: Path) -> np.ndarray:
    """Seconds from a frame's publication to the next changed packet on a wire.

    Each unit's packets are read in order; where its mode or speed changes, the
    latency is from the last frame published before it (the one the command answers:
    frames come every 0.1 s and commands answer within milliseconds).
    """
    stamps = np.array([f["wall"] for f in frames(recording) if f.get("wall")])
    last: dict[int, tuple[int, int]] = {}
    latencies = []
    for line in wire_log.read_text().splitlines():
        packet = json.loads(line)
        unit, command = packet["unit"], (packet["speed"], packet["mode"])
        changed = unit in last and last[unit] != command
        reversal_done = last.get(unit) == (0, 0)  # the off packet answered already
        last[unit] = command
        # After the last frame, all-off is the bridge's own, not an agent's answer.
        if not changed or reversal_done or packet["wall"] > stamps[-1] + 0.1:
            continue
        index = np.searchsorted(stamps, packet["wall"]) - 1
        if index >= 0:
            latencies.append(packet["wall"] - stamps[index])
    return np.array(latencies)


def end_point_m(truth: Path) -> np.ndarray:
    """The robot's last centre in the rig's truth."""
    _, x, y, _ = _truth(truth)
    return np.array([x[-1].mean(), y[-1].mean()])


def sim_end_point_m(seed: int) -> np.ndarray:
    """``bcsr sim --align --seed SEED``'s last centre."""
    from bcsr.launch.sim import run
    from bcsr.world.scenario import ScenarioOptions

    history = run(ScenarioOptions(seed=seed, align=True)).history
    return np.asarray(history.positions_m[-1]).mean(axis=0)


PROBE_SUBUNIT = 0
PROBE_S = 30.0
"""How long the latency probe runs (300 commands, 150 of them changes)."""


def probe_latencies(folder: Path, seed: int = 0) -> np.ndarray:
    """Seconds from an agent publishing a changed command to the unit's socket.

    ``bcsr launch --plant hardware`` runs as a user would, with the rig's camera and
    every agent but subunit 0's; this process plays agent 0: it answers every state
    frame with a command, alternating between forward and vibrate every second
    frame, and notes when it published each. The rig's wire log says when unit 0's
    socket received each change.
    """
    from bcsr.agents import protocol
    from bcsr.agents.bus import BusOptions, Inbox, open_session

    folder.mkdir(parents=True, exist_ok=True)
    subunits = 12
    ports = free_ports(subunits + 2)
    robot = folder / "robot.toml"
    robot.write_text(rig_robot_file(ports[:subunits], ports[-1]))
    endpoint = f"tcp/127.0.0.1:{ports[-2]}"
    credentials = access.generate("robot", subunits, folder / "keys")
    wire_log = folder / "wire.jsonl"
    group = ProcessGroup(folder / "logs")
    group.start("emulate", _rig_argv(robot, seed, "--wire-log", str(wire_log)))
    launch = subprocess.Popen(
        _launch_argv(
            robot,
            endpoint,
            folder / "keys",
            "--fail",
            str(PROBE_SUBUNIT),
            "--align",
            "--max-time",
            str(PROBE_S),
        ),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=folder,
    )
    published: list[tuple[float, int]] = []  # (wall time, mode)
    keys = protocol.Keys("robot")
    try:
        session = open_session(
            BusOptions(
                connect=(endpoint,),
                robot="robot",
                credentials_file=str(credentials[access.agent_role(PROBE_SUBUNIT)]),
            ),
            give_up_after_s=60.0,
        )
        with session:
            frames_in = Inbox(keep_latest=True)
            subscriber = session.declare_subscriber(keys.state, frames_in.callback)
            publisher = session.declare_publisher(
                keys.command(PROBE_SUBUNIT), express=True
            )
            token = session.liveliness().declare_token(keys.alive_agent(PROBE_SUBUNIT))
            encoder = protocol.CommandEncoder(PROBE_SUBUNIT)
            deadline = time.monotonic() + PROBE_S + 60.0
            last_seq = -1
            while launch.poll() is None and time.monotonic() < deadline:
                item = frames_in.get(0.5)
                if item is None:
                    continue
                frame = protocol.decode_state(item[1]).message
                if frame is None or frame.seq == last_seq:
                    continue
                last_seq = frame.seq
                eta = 1 if (frame.seq // 2) % 2 else 0
                payload = encoder.encode(len(published), frame.seq, eta, False, False)
                published.append((time.time(), 1 if eta else 3))
                publisher.put(payload)
            token.undeclare()
            subscriber.undeclare()
    finally:
        if launch.poll() is None:
            launch.terminate()
        launch.wait(timeout=60)
        group.stop_all()
    latencies = []
    previous = None
    for line in wire_log.read_text().splitlines():
        packet = json.loads(line)
        if packet["unit"] != PROBE_SUBUNIT:
            continue
        mode = packet["mode"]
        if previous is not None and mode != previous and mode in (1, 3):
            # The latest publication of this mode before the packet arrived.
            times = [t for t, m in published if m == mode and t <= packet["wall"]]
            if times:
                latencies.append(packet["wall"] - times[-1])
        previous = mode
    return np.array(latencies)


def bench_hardware(emit_json: bool = False, seed: int = 0) -> int:
    """Run the rig closed loop once and print its figures; 1 if a goal is missed."""
    folder = Path(tempfile.mkdtemp(prefix="bcsr-bench-hardware-"))
    if not emit_json:
        print(f"bench hardware: the rig and the bridge, realtime, logs in {folder}")
    run = closed_loop(folder / "closed-loop", seed)
    if run.returncode != 0:
        print(run.stderr[-2000:], file=sys.stderr)
        return 1
    positions, headings = pose_errors(run.recording, run.truth)
    answers = command_latencies(run.recording, run.wire_log)
    if not emit_json:
        print("bench hardware: the latency probe (agent 0 played by this process)")
    latencies = probe_latencies(folder / "latency", seed)
    ages = np.array([f["age"] for f in frames(run.recording) if f.get("age")])
    gap = float(np.linalg.norm(end_point_m(run.truth) - sim_end_point_m(seed)))
    figures = {
        "reached": float(bool(run.summary.get("reached"))),
        "time_s": run.summary.get("time_s"),
        "pose_error_p95_mm": 1000 * float(np.percentile(positions, 95)),
        "heading_error_p95_deg": math.degrees(float(np.percentile(headings, 95))),
        "pose_age_p95_s": float(np.percentile(ages, 95)),
        "command_latency_p50_ms": 1000 * float(np.percentile(latencies, 50)),
        "command_latency_p99_ms": 1000 * float(np.percentile(latencies, 99)),
        "command_changes": float(len(latencies)),
        "frame_to_wire_p50_ms": 1000 * float(np.percentile(answers, 50)),
        "frame_to_wire_p99_ms": 1000 * float(np.percentile(answers, 99)),
        "end_point_vs_sim_cm": 100 * gap,
    }
    if not emit_json:
        print(
            f"reached {bool(figures['reached'])} after {figures['time_s']:.1f} s; "
            f"pose error p95 {figures['pose_error_p95_mm']:.1f} mm, "
            f"{figures['heading_error_p95_deg']:.2f}° "
            f"(poses {figures['pose_age_p95_s']:.2f} s old at p95)"
        )
        print(
            f"end point {figures['end_point_vs_sim_cm']:.1f} cm from bcsr sim's; "
            f"frame to the unit's socket p50 {figures['frame_to_wire_p50_ms']:.1f} ms, "
            f"p99 {figures['frame_to_wire_p99_ms']:.1f} ms over {len(answers)} "
            "changes (the agents' decisions included)"
        )
        print(
            f"command latency, agent publishing to the unit's socket: p50 "
            f"{figures['command_latency_p50_ms']:.1f} ms, p99 "
            f"{figures['command_latency_p99_ms']:.1f} ms over {len(latencies)} changes"
        )
    return report("hardware", figures, GOALS, emit_json)

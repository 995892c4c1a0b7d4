"""The hardware bridge end to end against the rig (``bcsr emulate``), on loopback.

Real processes throughout: the rig (the model behind 12 emulated units on TCP, a
synthetic camera read by the real detector, or a bus tracker), ``bcsr launch --plant
hardware`` with the bridge, the coordinator and 12 agents. No fixed sleeps: the tests
wait on messages and on processes ending. Delays are measured and printed (``-s``),
not asserted; ``bcsr bench hardware`` reports the figures.
"""

import json
import math
import signal
import subprocess
import sys

import numpy as np
import pytest

from bcsr.agents import protocol
from bcsr.launch.bench_hardware import (
    closed_loop,
    end_point_m,
    frames,
    free_ports,
    pose_errors,
    sim_end_point_m,
)
from bcsr.launch.processes import python_module
from bcsr.world.hardware.emulator import rig_robot_file
from bcsr.world.runtime.recording import read_records
from tests.runtime_helpers import Bus, Collector

pytest.importorskip("pupil_apriltags")


def _wire(run) -> dict[int, list[dict]]:
    packets: dict[int, list[dict]] = {}
    for line in run.wire_log.read_text().splitlines():
        packet = json.loads(line)
        packets.setdefault(packet["unit"], []).append(packet)
    return packets


def _all_off_last(packets: list[dict], repeats: int = 5) -> bool:
    return [(p["speed"], p["mode"]) for p in packets[-repeats:]] == [(0, 0)] * repeats


def test_the_bridge_closes_the_loop_through_the_camera_and_ends_all_off(tmp_path):
    run = closed_loop(tmp_path, seed=0)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.summary["reached"] is True
    positions, headings = pose_errors(run.recording, run.truth)
    assert len(positions) > 5000
    assert np.percentile(positions, 95) <= 0.01
    assert np.percentile(headings, 95) <= math.radians(3.0)
    gap = np.linalg.norm(end_point_m(run.truth) - sim_end_point_m(0))
    assert gap <= 0.10
    recorded = frames(run.recording)
    assert all(f["jam_est"] and len(f["age"]) == 12 for f in recorded)
    wire = _wire(run)
    assert sorted(wire) == list(range(12))
    for unit, packets in wire.items():
        assert _all_off_last(packets), unit  # the task's end: all-off, repeatedly
    print(
        f"pose error p95 {1000 * np.percentile(positions, 95):.1f} mm, "
        f"{math.degrees(np.percentile(headings, 95)):.2f}°; end point {100 * gap:.1f} "
        "cm from bcsr sim's"
    )


def test_faults_fuzz_and_a_killed_agent_on_the_real_protocol(tmp_path):
    run = closed_loop(
        tmp_path,
        seed=1,
        camera=False,
        emulator_flags=(
            "--drop-link=2@6:3",
            "--hide-tag=4@14:1.5",
            "--freeze=10@24:2",
            "--garbage=6@2:25",
            "--garbage=7@2:25",
            "--garbage=8@2:10",
        ),
        launch_flags=("--align", "--kill", "9@20"),
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.summary["reached"] is True  # the robot still arrives
    reasons = {(f["id"], f["reason"]) for f in run.summary["failures"]}
    assert {
        (2, "link down"),
        (4, "not tracked"),
        (10, "link down"),
        (9, "liveliness token dropped"),
    } <= reasons
    events = [r for r in read_records(run.recording) if r.get("kind") == "event"]
    rejoined = {e["id"] for e in events if e["event"] == "rejoined"}
    assert {2, 4, 10} <= rejoined
    # The killed agent's unit gets nothing but off once its failure is seen.
    killed = next(e for e in events if e["event"] == "failed" and e["id"] == 9)
    wire = _wire(run)
    after = [p for p in wire[9] if p["wall"] > killed["wall"] + 0.01]
    assert after and all((p["speed"], p["mode"]) == (0, 0) for p in after)
    kill = next(f for f in run.summary["failures"] if f["id"] == 9)
    killed_at = killed["wall"] - (kill["detection_delay_s"] or 0.0)
    first_off = next(
        p["wall"]
        for p in wire[9]
        if p["wall"] >= killed_at and (p["speed"], p["mode"]) == (0, 0)
    )
    # Every bad packet was counted, and none ran.
    stats = json.loads(run.stats.read_text())
    sent = stats["bad_packets_sent"]
    assert sent >= 10_000  # 10 a report, 20 reports a second, 60 unit-seconds
    bridge_log = (run.folder / "run" / "logs" / "world.log").read_text()
    assert f" {sent} bad unit packets" in bridge_log
    # Each garbage spell ended with 10 kB and no delimiter: the link was dropped.
    assert stats["undelimited_sent"] == 3
    assert " 3 links dropped for framing" in bridge_log
    assert {(6, "link down"), (7, "link down"), (8, "link down")} <= reasons
    assert not list(tmp_path.rglob("bcsr-evaluated"))
    # When the rig's faults began, and when the bridge said so (wall clock).
    truth = [json.loads(line) for line in run.truth.read_text().splitlines()]
    rig_wall = {round(t["t"], 1): t["wall"] for t in truth}
    detected = {
        e["id"]: e["wall"] for e in events if e["event"] == "failed" and e["id"] != 9
    }
    print(
        "failed after: link dropped "
        f"{detected[2] - rig_wall[6.0]:.2f} s, tag hidden "
        f"{detected[4] - rig_wall[14.0]:.2f} s, unit frozen "
        f"{detected[10] - rig_wall[24.0]:.2f} s; the killed agent's unit off "
        f"{first_off - killed_at:.3f} s after the kill"
    )


def test_sigterm_to_the_bridge_sends_all_off_to_every_unit(tmp_path):
    bus = Bus(tmp_path / "logs")
    ports = free_ports(13)
    robot = tmp_path / "robot.toml"
    robot.write_text(rig_robot_file(ports[:12], None, robot=bus.robot))
    wire_log = tmp_path / "wire.jsonl"
    try:
        bus.processes.start(
            "emulate",
            python_module(
                "bcsr.world.hardware.emulator",
                "--robot",
                str(robot),
                "--wire-log",
                str(wire_log),
                "--connect",
                bus.endpoint,
            ),
        )
        bridge = bus.processes.start(
            "bridge",
            python_module(
                "bcsr.world.hardware.bridge_process",
                "--robot",
                str(robot),
                "--listen",
                bus.endpoint,
            ),
        )
        bus.start_coordinator("--align", "--target", "5,0")
        for subunit in range(12):
            bus.start_agent(subunit)
        states = Collector(bus.open(), bus.keys.state, protocol.decode_state)
        states.wait_for(lambda f: f.time_s >= 3.0 and not f.failed, "a running robot")
        bridge.popen.send_signal(signal.SIGTERM)
        assert bridge.popen.wait(timeout=60) == 0
        bus.processes.children["emulate"].popen.send_signal(signal.SIGTERM)
        bus.processes.children["emulate"].popen.wait(timeout=60)
    finally:
        bus.close()
    packets: dict[int, list[dict]] = {}
    for line in wire_log.read_text().splitlines():
        packet = json.loads(line)
        packets.setdefault(packet["unit"], []).append(packet)
    assert sorted(packets) == list(range(12))
    for unit, received in packets.items():
        assert any(p["mode"] != 0 for p in received), unit  # it was running
        assert _all_off_last(received), unit


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["bridge", "--robot", "ROBOT", "--clock", "lockstep"], "realtime only"),
        (
            [
                "launch",
                "--plant",
                "hardware",
                "--robot",
                "ROBOT",
                "--clock",
                "lockstep",
            ],
            "realtime only",
        ),
        (["bridge", "--robot", "absent.toml"], "cannot read robot file"),
        (["emulate", "--robot", "ROBOT", "--drop-link", "99@1"], "beyond the robot"),
        (["emulate"], "--robot FILE.toml is needed"),
        (["bridge"], "--robot FILE.toml is needed"),
    ],
)
def test_bad_hardware_invocations_exit_2_with_a_message(tmp_path, argv, says):
    robot = tmp_path / "robot.toml"
    robot.write_text(rig_robot_file(free_ports(12), None))
    argv = [str(robot) if a == "ROBOT" else a for a in argv]
    result = subprocess.run(
        [sys.executable, "-m", "bcsr.launch", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert result.returncode == 2
    assert says in result.stderr

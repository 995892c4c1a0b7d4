"""The secure bus: zenoh authentication and access control, with real processes.

``bcsr launch`` is secure by default: each child has its own role's credentials and
the world enforces default-deny access rules (``bcsr.agents.access``). An intruder
without credentials cannot connect; one holding agent 3's credentials cannot act as
anyone else, and the run is exactly an undisturbed lockstep run.
"""

import json
import os
import stat
import subprocess
import sys
import threading
import time
import uuid

import pytest
import zenoh

from bcsr.agents import access, protocol
from bcsr.agents.bus import BusOptions, open_session
from bcsr.launch.launcher import free_loopback_endpoint
from bcsr.world.scenario import ScenarioOptions
from tests.bus_fuzzer import BusFuzzer
from tests.runtime_helpers import Collector, assert_reproduces_sim


def test_credentials_are_private_and_never_repr_their_password(tmp_path):
    files = access.generate("robot", 3, tmp_path / "keys")
    assert stat.S_IMODE(os.stat(tmp_path / "keys").st_mode) == 0o700
    for path in [*files.values(), tmp_path / "keys" / access.DICTIONARY_FILE]:
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    credentials = access.load(files["agent-2"])
    assert credentials.password not in repr(credentials)
    assert {"agent-0", "agent-2", "world", "coordinator", "monitor"} <= set(files)
    world = access.load(files["world"])
    assert world.access_control["default_permission"] == "deny"
    assert os.path.isabs(world.dictionary_file)


def _stop(launch: subprocess.Popen) -> None:
    """End a launch that is still running as Ctrl-C would: it stops its children.

    (A SIGKILL would leave them running: the launcher could not stop them.)
    """
    if launch.poll() is None:
        launch.terminate()
        try:
            launch.wait(timeout=60)
        except subprocess.TimeoutExpired:
            launch.kill()


def _attack(session: zenoh.Session, keys: protocol.Keys, stop: threading.Event):
    """Agent 3's credentials, used for everything but agent 3's own part."""
    forged_frame = protocol.StateFrame(10**9, 1.0, [0.0] * 12, [0.0] * 12, [0.0] * 12)
    done = protocol.GoalMessage(
        seq=2**61, state_seq=2**61, task="track", target_m=(-3.0, 0.0), done=True
    )
    reset = protocol.ResetMessage(seq=7, seed=1, max_ticks=10)
    token = session.liveliness().declare_token(keys.alive_agent(5))
    sent = 0
    while not stop.is_set():
        command = protocol.CommandMessage(5, sent, 2**61, -1, False)
        session.put(keys.command(5), protocol.encode(command))
        session.put(keys.state, protocol.encode(forged_frame))
        session.put(keys.goal, protocol.encode(done))
        session.put(keys.reset, protocol.encode(reset))
        sent += 1
        stop.wait(0.01)
    token.undeclare()
    return sent


def test_an_intruder_is_refused_and_the_run_is_undisturbed(tmp_path):
    robot = "s" + uuid.uuid4().hex[:10]
    keys = protocol.Keys(robot)
    files = access.generate(robot, 12, tmp_path / "keys")
    endpoint = free_loopback_endpoint()
    launch = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "bcsr.launch",
            "launch",
            "--align",
            "--seed",
            "3",
            "--clock",
            "lockstep",
            "--robot",
            robot,
            "--listen",
            endpoint,
            "--keys",
            str(tmp_path / "keys"),
            "--json",
            "--out",
            str(tmp_path / "run"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    stop = threading.Event()
    try:
        intruder = open_session(
            BusOptions(
                connect=(endpoint,),
                robot=robot,
                credentials_file=str(files["agent-3"]),
            ),
            give_up_after_s=60.0,
        )
        with intruder:
            # Without credentials, the world (which is up: agent 3's got in) refuses.
            with pytest.raises(ConnectionError):
                open_session(
                    BusOptions(connect=(endpoint,), robot=robot), give_up_after_s=2.0
                )
            attacker = threading.Thread(
                target=_attack, args=(intruder, keys, stop), daemon=True
            )
            attacker.start()
            out, err = launch.communicate(timeout=600)
            stop.set()
            attacker.join(timeout=10)
    finally:
        stop.set()
        _stop(launch)
    assert launch.returncode == 0, err[-3000:]
    summary = json.loads(out)
    assert summary["secure"] is True and summary["failures"] == []
    frames, _ = assert_reproduces_sim(
        summary, tmp_path / "run" / "run.msgpack", ScenarioOptions(align=True, seed=3)
    )
    assert all(frame["dropped"] == 0 for frame in frames)  # no forgery got in


def _launch(tmp_path, robot, endpoint, *flags):
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "bcsr.launch",
            "launch",
            "--align",
            "--robot",
            robot,
            "--listen",
            endpoint,
            *flags,
            "--json",
            "--out",
            str(tmp_path / "run"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_fuzz_with_agent_3s_credentials_touches_only_subunit_3(tmp_path):
    """A compromised (or buggy) agent 3: 10,000 fuzz messages on every key."""
    robot = "f" + uuid.uuid4().hex[:10]
    keys = protocol.Keys(robot)
    files = access.generate(robot, 12, tmp_path / "keys")
    endpoint = free_loopback_endpoint()
    # A target nearer than the default: the robot still has to arrive, in half the
    # time (the fuzz takes less than that).
    launch = _launch(
        tmp_path, robot, endpoint, "--keys", str(tmp_path / "keys"), "--target", "1,0"
    )
    try:
        session = open_session(
            BusOptions(
                connect=(endpoint,), robot=robot, credentials_file=str(files["agent-3"])
            ),
            give_up_after_s=60.0,
        )
        with session:
            fuzzer = BusFuzzer(session, keys, 12, listen_on=keys.state)
            fuzzer.learn(keys.state)
            fuzz_started = time.monotonic()
            assert fuzzer.run(messages=10_000, seconds=60.0) == 10_000
            print(f"10,000 fuzz messages in {time.monotonic() - fuzz_started:.1f} s")
            out, err = launch.communicate(timeout=600)
    finally:
        _stop(launch)
    assert launch.returncode == 0, err[-3000:]
    summary = json.loads(out)
    assert summary["reached"] is True
    assert {f["id"] for f in summary["failures"]} <= {3}
    assert not any(ended["died"] for ended in summary["exits"])  # none crashed


def test_fuzz_on_an_insecure_launch_crashes_nothing_and_is_counted(tmp_path):
    """No credentials needed: 10,000 fuzz messages; every malformed one the world
    hears is counted in its stopped event."""
    robot = "i" + uuid.uuid4().hex[:10]
    keys = protocol.Keys(robot)
    endpoint = free_loopback_endpoint()
    launch = _launch(tmp_path, robot, endpoint, "--insecure", "--max-time", "25")
    stopped = []
    try:
        session = open_session(
            BusOptions(connect=(endpoint,), robot=robot), give_up_after_s=60.0
        )
        with session:
            events = session.declare_subscriber(
                keys.event,
                lambda s: stopped.append(protocol.decode_event(s.payload.to_bytes())),
            )
            # Stale and future sequence numbers too: the receivers' windows refuse
            # them (protocol.SequenceWindow, and the world's bounds).
            fuzzer = BusFuzzer(session, keys, 12)
            fuzzer.learn(keys.state)
            sent_at: list[tuple[float, str, bytes]] = []
            original = fuzzer.payload

            def noted() -> bytes:
                payload = original()
                key = fuzzer.targets[fuzzer.sent % len(fuzzer.targets)]
                sent_at.append((time.time(), key, payload))
                return payload

            fuzzer.payload = noted  # type: ignore[method-assign]
            assert fuzzer.run(messages=10_000, seconds=20.0) == 10_000
            out, err = launch.communicate(timeout=600)
            events.undeclare()
    finally:
        _stop(launch)
    assert launch.returncode == 0, err[-3000:]
    summary = json.loads(out)
    # Nothing crashed. (Forged messages may still end a child's run early and
    # cleanly: an insecure bus trusts everyone on it.)
    assert all(ended["code"] == 0 for ended in summary["exits"]), summary["exits"]
    assert len(summary["exits"]) == 14  # every child, each with its code
    stop = next(r.message for r in stopped if r.message and r.message.kind == "stopped")
    dropped = json.loads(stop.detail)["dropped"]
    # What the world must have counted: malformed commands and goals (by the codec,
    # a command also when its id is not its key's), and every reset (this world
    # serves no episodes), sent until shortly before it stopped.
    expected = 0
    for wall, key, payload in sent_at:
        if wall > stop.wall_time_s - 0.5:
            continue
        if key == keys.reset:
            expected += 1
        elif key == keys.goal:
            expected += protocol.decode_goal(payload).message is None
        elif key.endswith("/command"):
            command = protocol.decode_command(payload, 12).message
            expected += command is None or keys.command(command.subunit_id) != key
    assert expected > 1000
    assert dropped >= expected


def test_on_an_insecure_bus_sequence_attacks_fail_and_the_rest_are_counted(tmp_path):
    """The probe's one-shot forgeries (issue #14), once each mid-run: the sequence
    attacks change nothing, and the world counts every other forgery it can tell."""
    robot = "q" + uuid.uuid4().hex[:10]
    keys = protocol.Keys(robot)
    endpoint = free_loopback_endpoint()
    launch = _launch(
        tmp_path, robot, endpoint, "--insecure", "--clock", "lockstep", "--seed", "3"
    )
    try:
        session = open_session(
            BusOptions(connect=(endpoint,), robot=robot), give_up_after_s=60.0
        )
        with session:
            frames = Collector(session, keys.state, protocol.decode_state)
            events = Collector(session, keys.event, protocol.decode_event)
            frames.wait_for(lambda frame: frame.seq >= 20, "frame 20")
            forgeries = {
                # state_seq far ahead: it would stop subunit 5 for the rest of the run
                keys.command(5): protocol.CommandMessage(5, 0, 2**62, -1, False),
                # a huge goal count on a stale frame: it would shut out real goals
                keys.goal: protocol.GoalMessage(
                    seq=2**62, state_seq=0, task="track", target_m=(-3.0, 0.0), jam=True
                ),
                # a frame far ahead: it would end the coordinator's task
                keys.state: protocol.StateFrame(
                    10**9, 1.0, [0.0] * 12, [0.0] * 12, [0.0] * 12
                ),
                keys.event: protocol.EventMessage("failed", 4, 1.0, time.time()),
                keys.outcome: protocol.OutcomeMessage({"reached": True, "time_s": 1.2}),
            }
            for key, message in forgeries.items():
                session.put(key, protocol.encode(message))
            done = protocol.GoalMessage(
                seq=2**62, state_seq=2**62, task="track", target_m=(0, 0), done=True
            )
            session.put(keys.goal, protocol.encode(done))
            out, err = launch.communicate(timeout=600)
            stopped = events.wait_for(lambda e: e.kind == "stopped", "stopped event")
    finally:
        _stop(launch)
    assert launch.returncode == 0, err[-3000:]
    summary = json.loads(out)
    # The summary's end is the real run's, not the forged outcome's.
    assert_reproduces_sim(
        summary, tmp_path / "run" / "run.msgpack", ScenarioOptions(align=True, seed=3)
    )
    assert summary["reached"] is True
    refused = json.loads(stopped.detail)["refused"]
    assert refused == {
        "answers a frame not yet sent": 1,
        "computed from a frame not yet sent": 1,
        "another session publishes as the world": 2,
        "an outcome before the task ended": 1,
    }

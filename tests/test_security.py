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
import uuid

import numpy as np
import pytest
import zenoh

from bcsr.agents import access, protocol
from bcsr.agents.bus import BusOptions, open_session
from bcsr.launch.launcher import free_loopback_endpoint
from bcsr.launch.sim import run
from bcsr.world.runtime.recording import read_records
from bcsr.world.scenario import ScenarioOptions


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
        if launch.poll() is None:
            launch.kill()
    assert launch.returncode == 0, err[-3000:]
    summary = json.loads(out)
    assert summary["secure"] is True and summary["failures"] == []
    frames = [
        r
        for r in read_records(tmp_path / "run" / "run.msgpack")
        if r["kind"] == "frame"
    ]
    history = run(ScenarioOptions(align=True, seed=3)).history
    assert len(frames) == len(history)
    for tick, frame in enumerate(frames):
        positions = np.column_stack([frame["x"], frame["y"]])
        assert np.abs(positions - history.positions_m[tick]).max() <= 1e-6
        assert frame["dropped"] == 0  # nothing forged even reached the world
    assert summary["time_s"] == pytest.approx(history.times_s[-1])

"""Real processes on a real zenoh bus, for the runtime tests.

Every test gets its own robot name and a free loopback port, so tests never hear each
other; multicast scouting is off (agents.bus). Readiness is awaited on liveliness tokens
or on messages, never on fixed sleeps.
"""

import json
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
import zenoh

from bcsr.agents import protocol
from bcsr.agents.bus import BusOptions, open_session
from bcsr.launch.history import History
from bcsr.launch.launcher import free_loopback_endpoint
from bcsr.launch.processes import ProcessGroup, agent_command, python_module
from bcsr.launch.sim import run
from bcsr.world.runtime.recording import read_records
from bcsr.world.scenario import ScenarioOptions

PATIENCE_S = 60.0
"""Upper bound on any wait, so a broken runtime fails the test instead of hanging it.
It bounds waiting only; no assertion is made on how long anything took."""


class Bus:
    """A robot name, an endpoint, the processes started on it and a test session."""

    def __init__(self, log_directory: Path) -> None:
        self.robot = "t" + uuid.uuid4().hex[:10]
        self.keys = protocol.Keys(self.robot)
        self.endpoint = free_loopback_endpoint()
        self.processes = ProcessGroup(log_directory)
        self.session: zenoh.Session | None = None
        self.credentials_file: str | None = None
        """The test session's credentials, for a secure world (``monitor``'s)."""

    def start_world(self, *flags: str, name: str = "world") -> None:
        self.processes.start(
            name,
            python_module(
                "bcsr.world.runtime.world_process",
                "--robot",
                self.robot,
                "--listen",
                self.endpoint,
                *flags,
            ),
        )

    def start_world_behind_hub(self, *flags: str) -> None:
        """A world that connects to the test's hub (``open_hub``) instead of
        listening, so the bus outlives it: it can be killed and started again."""
        self.processes.start(
            "world",
            python_module(
                "bcsr.world.runtime.world_process",
                "--robot",
                self.robot,
                "--connect",
                self.endpoint,
                *flags,
            ),
        )

    def start_coordinator(self, *flags: str) -> None:
        self.processes.start(
            "coordinator",
            python_module(
                "bcsr.world.coordinator.process",
                "--robot",
                self.robot,
                "--connect",
                self.endpoint,
                *flags,
            ),
        )

    def start_agent(self, subunit: int, *flags: str, name: str | None = None) -> None:
        self.processes.start(
            name or f"agent-{subunit}",
            agent_command(subunit, self.robot, self.endpoint, *flags),
        )

    def open_hub(self) -> zenoh.Session:
        """Open the test's session as the bus's hub: a peer listening on the endpoint,
        standing in for a zenoh router, so it outlives any process under test."""
        self.session = open_session(
            BusOptions(listen=(self.endpoint,), robot=self.robot), serves=True
        )
        return self.session

    def open(self) -> zenoh.Session:
        if self.session is None:
            self.session = open_session(
                BusOptions(
                    connect=(self.endpoint,),
                    robot=self.robot,
                    credentials_file=self.credentials_file,
                ),
                give_up_after_s=PATIENCE_S,
            )
        return self.session

    def wait_alive(self, key: str) -> None:
        """Until a liveliness token matching ``key`` exists."""
        session = self.open()
        deadline = time.monotonic() + PATIENCE_S
        while time.monotonic() < deadline:
            replies = list(session.liveliness().get(key, timeout=1.0))
            if any(reply.ok is not None for reply in replies):
                return
        raise TimeoutError(f"nothing alive at {key}")

    def close(self) -> None:
        if self.session is not None:
            self.session.close()
        self.processes.stop_all()


class Collector:
    """Collects decoded messages from a key; ``wait_for`` blocks until one matches."""

    def __init__(self, session: zenoh.Session, key: str, decode) -> None:
        self.decode = decode
        self.messages: list = []
        self._condition = threading.Condition()
        self.subscriber = session.declare_subscriber(key, self._callback)

    def _callback(self, sample: zenoh.Sample) -> None:
        message = self.decode(sample.payload.to_bytes()).message
        if message is not None:
            with self._condition:
                self.messages.append(message)
                self._condition.notify_all()

    def clear(self) -> None:
        """Forget the messages collected so far."""
        with self._condition:
            self.messages.clear()

    def wait_for(self, predicate, what: str):
        deadline = time.monotonic() + PATIENCE_S
        with self._condition:
            while True:
                for message in self.messages:
                    if predicate(message):
                        return message
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(f"no {what}")
                self._condition.wait(remaining)


def run_launch(*flags: str, out: Path) -> dict:
    """``bcsr launch ... --json`` as a user runs it; returns its summary."""
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "bcsr.launch",
            "launch",
            *flags,
            "--json",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout)


def assert_no_lockstep_timeouts(summary: dict) -> None:
    """A lockstep run reproduces ``bcsr sim`` only if no tick timed out: say so
    first, rather than fail on a diverged trajectory."""
    assert summary["world"]["lockstep_timeouts"] == 0, (
        "a lockstep tick timed out (a process stalled past the world's lockstep "
        "timeout), so this run cannot reproduce bcsr sim exactly"
    )


def assert_reproduces_sim(
    summary: dict, recording: Path, options: ScenarioOptions
) -> tuple[list[dict], History]:
    """The lockstep run ``recording`` is ``bcsr sim``'s run of ``options``: the same
    positions at every tick (within 1 µm) and the same end. Returns its frames and
    sim's history, for the caller's own checks of each tick."""
    assert_no_lockstep_timeouts(summary)
    frames = [r for r in read_records(recording) if r["kind"] == "frame"]
    history = run(options).history
    assert len(frames) == len(history)
    for tick, frame in enumerate(frames):
        positions = np.column_stack([frame["x"], frame["y"]])
        assert np.abs(positions - history.positions_m[tick]).max() <= 1e-6
    assert summary["time_s"] == pytest.approx(history.times_s[-1])
    return frames, history

"""Kill everything: many short launches, each with one random SIGKILL (issue #15).

The victim is an agent, the coordinator, the world or the launcher itself. However
it goes, no process of the launch outlives it, the death is reported (on stderr and
in the summary), and the launcher's exit code is non-zero. Bounded to 60 s.
"""

import json
import os
import random
import signal
import time

from bcsr.agents.protocol import decode_event
from tests.runtime_helpers import PATIENCE_S, Collector
from tests.test_supervision import Launch, _await_gone, _gone, _parent_of

SOAK_S = 25.0
"""How long to keep starting launches (each kind of victim at least twice, as a rule):
with the last round's end, well within 60 s."""

VICTIMS = ("agent", "coordinator", "world", "launcher")


def _children(pid: int) -> list[int]:
    return [
        int(entry)
        for entry in os.listdir("/proc")
        if entry.isdigit() and not _gone(int(entry)) and _parent_of(int(entry)) == pid
    ]


def _one_run(tmp_path, rng: random.Random, victim: str) -> None:
    launch = Launch(tmp_path, "--subunits", "6", "--max-time", "600")
    try:
        # Subscribed first: a declaration takes a moment to reach the world, and the
        # failure event comes milliseconds after the kill.
        events = Collector(launch.bus.open(), launch.keys.event, decode_event)
        for subunit in range(6):
            launch.bus.wait_alive(launch.keys.alive_agent(subunit))
        children = _children(launch.popen.pid)
        assert len(children) == 8, children  # world, coordinator, six agents
        if victim == "launcher":
            launch.popen.kill()
            assert launch.popen.wait(timeout=PATIENCE_S) == -signal.SIGKILL
            assert _await_gone(children) == [], "orphans of a killed launcher"
            return
        subunit = rng.randrange(6)
        module = {
            "agent": f"agent_process --id {subunit}",
            "coordinator": "coordinator.process",
            "world": "world_process",
        }[victim]
        os.kill(launch.pid_of(module), signal.SIGKILL)
        if victim == "agent":
            # The robot goes on without it (the world fails the subunit): end the
            # run as a user would, once the world has seen it.
            events.wait_for(
                lambda e: e.kind == "failed" and e.subunit_id == subunit,
                f"a failed event for subunit {subunit}",
            )
            launch.popen.send_signal(signal.SIGTERM)
        code, summary, err = launch.finish()
        assert code != 0, (victim, err[-2000:])
        name = f"agent-{subunit}" if victim == "agent" else victim
        died = [e for e in summary["exits"] if e["name"] == name and e["died"]]
        assert [e["signal"] for e in died] == ["SIGKILL"], (victim, summary["exits"])
        assert f"{name} (pid" in err and "SIGKILL" in err, (victim, err[-2000:])
        assert _await_gone(children) == [], f"orphans after killing the {victim}"
    finally:
        launch.close()


def test_kill_everything_soak_leaves_no_orphans_and_reports_every_death(tmp_path):
    rng = random.Random(20261217)
    started = time.monotonic()
    runs: list[str] = []
    while time.monotonic() - started < SOAK_S or len(runs) < len(VICTIMS):
        # Every kind of victim in each round, in a random order.
        for victim in rng.sample(VICTIMS, len(VICTIMS)):
            _one_run(tmp_path / f"run-{len(runs)}", rng, victim)
            runs.append(victim)
    assert set(runs) == set(VICTIMS)
    print(json.dumps({"runs": len(runs)}))

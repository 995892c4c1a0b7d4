"""``bcsr bench runtime``: speed of the distributed runtime with real processes.

Measures, on this machine: lockstep ticks per second with 12 and 96 agent processes,
and with 12 on a secure bus (``bcsr.agents.access``) next to the insecure run;
realtime command latency (state frame published to the command arriving at the world,
where it is applied at the next step), p50 and p99; resident memory per agent process;
time from starting 96 agents until all are live; failure detection delay after SIGKILL.

The runs have fixed lengths (60 and 20 simulated seconds in lockstep with 12 and 96
agents, 20 s in realtime with three kills), long enough for steady figures and the
kills; ``bcsr bench --seconds`` is for ``physics`` only and is refused here.
"""

import json
import statistics
import tempfile
import threading
import time
from pathlib import Path

from bcsr.agents import access, protocol
from bcsr.agents.bus import BusOptions, open_session
from bcsr.launch.goals import Goals, report
from bcsr.launch.launcher import free_loopback_endpoint
from bcsr.launch.processes import ProcessGroup, agent_command, python_module
from bcsr.world.scenario import ScenarioOptions
from bcsr.world.scenario_arguments import TASK_FIELDS, WORLD_FIELDS, scenario_argv

SECURITY_PAIRS = 3
"""Insecure and secure runs taken in turn for the secure bus's overhead."""

GOALS: Goals = {
    "lockstep_ticks_per_s_12": (">=", 500.0),
    "lockstep_ticks_per_s_96": (">=", 50.0),
    "realtime_latency_p99_ms_12": ("<=", 3.0),
    "agent_rss_mb_max": ("<=", 30.0),
    "all_96_live_s": ("<=", 10.0),
    "detection_delay_s_max": ("<=", 0.5),
    "secure_vs_insecure_12": (">=", 0.85),
}
"""What issues #3 and #14 ask for (secure within 15 % of insecure)."""


class _Run:
    """World, coordinator and N agents on a fresh robot name and port."""

    def __init__(
        self, subunits: int, clock: str, max_time_s: float, secure: bool = False
    ) -> None:
        self.robot = f"bench{int(time.time() * 1000) % 10**9}"
        self.keys = protocol.Keys(self.robot)
        self.endpoint = free_loopback_endpoint()
        self.subunits = subunits
        self.processes = ProcessGroup(Path(tempfile.mkdtemp(prefix="bcsr-bench-")))
        # Secure: every process its role's credentials, the world enforcing the rules
        # (as bcsr launch does by default).
        credentials = {}
        if secure:
            assert self.processes.log_directory is not None
            credentials = access.generate(
                self.robot, subunits, self.processes.log_directory / "keys"
            )

        def role(name: str) -> list[str]:
            return ["--credentials", str(credentials[name])] if credentials else []

        # The steady work of a moving robot: a target too far to reach in the run.
        scenario = ScenarioOptions(
            subunits=subunits, max_time_s=max_time_s, align=True, target_m=(100.0, 0.0)
        )
        robot = ["--robot", self.robot]
        self.events: list[protocol.EventMessage] = []
        self._condition = threading.Condition()
        self.session = None
        self.processes.start(
            "world",
            python_module(
                "bcsr.world.runtime.world_process",
                *scenario_argv(scenario, WORLD_FIELDS),
                *robot,
                "--clock",
                clock,
                "--listen",
                self.endpoint,
                *role(access.WORLD),
            ),
        )
        self.session = open_session(
            BusOptions(
                connect=(self.endpoint,),
                robot=self.robot,
                credentials_file=(
                    str(credentials[access.MONITOR]) if credentials else None
                ),
            ),
            give_up_after_s=30,
        )
        self.subscriber = self.session.declare_subscriber(self.keys.event, self._event)
        self.processes.start(
            "coordinator",
            python_module(
                "bcsr.world.coordinator.process",
                *scenario_argv(scenario, WORLD_FIELDS + TASK_FIELDS),
                *robot,
                "--connect",
                self.endpoint,
                *role(access.COORDINATOR),
            ),
        )
        self.agents_started = time.time()
        for subunit in range(subunits):
            self.processes.start(
                f"agent-{subunit}",
                agent_command(
                    subunit,
                    self.robot,
                    self.endpoint,
                    *role(access.agent_role(subunit)),
                ),
            )

    def _event(self, sample) -> None:
        event = protocol.decode_event(sample.payload.to_bytes()).message
        if event is not None:
            with self._condition:
                self.events.append(event)
                self._condition.notify_all()

    def wait_event(self, kind: str, timeout_s: float = 120.0) -> protocol.EventMessage:
        deadline = time.monotonic() + timeout_s
        with self._condition:
            while True:
                for event in self.events:
                    if event.kind == kind:
                        return event
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(f"no {kind} event")
                self._condition.wait(remaining)

    def agent_rss_mb(self) -> list[float]:
        sizes = []
        for name, child in self.processes.children.items():
            if name.startswith("agent-") and child.running():
                status = Path(f"/proc/{child.pid}/status").read_text()
                kilobytes = int(status.split("VmRSS:")[1].split()[0])
                sizes.append(kilobytes / 1024.0)
        return sizes

    def close(self) -> None:
        self.subscriber.undeclare()
        self.session.close()
        self.processes.stop_all()


def measure(
    subunits: int, clock: str, max_time_s: float, kill: int = 0, secure: bool = False
) -> dict:
    """One run: join time, statistics of the world, RSS, detection delays."""
    run = _Run(subunits, clock, max_time_s, secure)
    try:
        started = run.wait_event("started")
        all_live_s = started.wall_time_s - run.agents_started
        rss = run.agent_rss_mb()
        delays = []
        if kill:
            time.sleep(1.0)  # let the run settle into its loop before the fault
            for subunit in range(kill):
                killed_at = run.processes.kill(f"agent-{subunit}")
                event = None
                deadline = time.monotonic() + 10
                while event is None and time.monotonic() < deadline:
                    with run._condition:
                        event = next(
                            (
                                e
                                for e in run.events
                                if e.kind == "failed" and e.subunit_id == subunit
                            ),
                            None,
                        )
                        if event is None:
                            run._condition.wait(0.5)
                if event is not None:
                    delays.append(event.wall_time_s - killed_at)
        stopped = run.wait_event("stopped", timeout_s=max_time_s * 20 + 60)
        figures = json.loads(stopped.detail)
        return {
            "subunits": subunits,
            "clock": clock,
            "all_live_s": all_live_s,
            "agent_rss_mb": rss,
            "detection_delays_s": delays,
            **figures,
        }
    finally:
        run.close()


def bench_runtime(emit_json: bool = False) -> int:
    """Print the runtime figures; exit 1 if a goal is missed."""
    figures: dict[str, float | None] = {}

    def show(text: str) -> None:
        if not emit_json:
            print(text, flush=True)

    for n in (12, 96):
        result = measure(n, "lockstep", max_time_s=60.0 if n == 12 else 20.0)
        figures[f"lockstep_ticks_per_s_{n}"] = result["ticks_per_s"]
        show(
            f"lockstep, {n:2d} agents: {result['ticks_per_s']:7.1f} ticks/s "
            f"({result['ticks']} ticks, {result['lockstep_timeouts']} timeouts)"
        )
        if n == 96:
            figures["all_96_live_s"] = result["all_live_s"]
            figures["agent_rss_mb_max"] = max(result["agent_rss_mb"])
            figures["agent_rss_mb_mean"] = statistics.mean(result["agent_rss_mb"])
            show(
                f"96 agents live {result['all_live_s']:.2f} s after they were started; "
                f"resident memory per agent "
                f"{figures['agent_rss_mb_mean']:.1f} MB mean, "
                f"{figures['agent_rss_mb_max']:.1f} MB max"
            )
    # The price of the secure bus (zenoh's authentication and access rules): three
    # runs each way, taken in turn so that the machine's drift falls on both alike.
    runs: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(SECURITY_PAIRS):
        for secure in (False, True):
            result = measure(12, "lockstep", max_time_s=30.0, secure=secure)
            runs[secure].append(result["ticks_per_s"])
    insecure, secure_median = (statistics.median(runs[k]) for k in (False, True))
    figures["lockstep_ticks_per_s_12_insecure_median"] = insecure
    figures["lockstep_ticks_per_s_12_secure_median"] = secure_median
    figures["secure_vs_insecure_12"] = secure_median / insecure if insecure else None
    show(
        "lockstep, 12 agents, insecure / secure in turn: "
        + ", ".join(f"{a:.0f} / {b:.0f}" for a, b in zip(*runs.values(), strict=True))
        + f" ticks/s; medians {insecure:.0f} / {secure_median:.0f}: secure is "
        f"{100 * (figures['secure_vs_insecure_12'] or 0):.0f} % of insecure"
    )
    result = measure(12, "realtime", max_time_s=20.0, kill=3)
    figures["realtime_latency_p50_ms_12"] = 1e3 * result["latency_p50_s"]
    figures["realtime_latency_p99_ms_12"] = 1e3 * result["latency_p99_s"]
    figures["detection_delay_s_max"] = max(result["detection_delays_s"])
    figures["detection_delay_s_mean"] = statistics.mean(result["detection_delays_s"])
    show(
        f"realtime, 12 agents: command latency p50 "
        f"{figures['realtime_latency_p50_ms_12']:.2f} ms, p99 "
        f"{figures['realtime_latency_p99_ms_12']:.2f} ms"
    )
    show(
        f"failure detection after SIGKILL: "
        f"{1e3 * figures['detection_delay_s_mean']:.0f} "
        f"ms mean, {1e3 * figures['detection_delay_s_max']:.0f} ms max "
        f"({len(result['detection_delays_s'])} kills)"
    )
    return report("runtime", figures, GOALS, emit_json)

"""``bcsr bench env``: steps per second of the PettingZoo env, next to MPE2's.

Both envs are stepped with random actions drawn beforehand (so the figure is the env's
cost, not the sampler's) for N = 12 and N = 96 agents, best of five alternated runs
each (as ``timeit`` reports: the run least disturbed by the rest of the machine):
ours (``bcsr.world.bcsr_v1``, in-process backend) and PettingZoo's MPE2
``simple_spread_v3`` with as many agents, if ``mpe2`` is installed
(``pip install -e '.[bench]'``); without it the comparison is reported skipped, not
missed, since the optional package is absent rather than the env slow. An episode that
ends is reset, off the clock.
"""

import time
from collections.abc import Callable

import numpy as np

from bcsr.launch.goals import Goals, report

GOALS: Goals = {
    "bcsr_steps_per_s_12_over_mpe2": (">=", 10.0),
    "bcsr_steps_per_s_96": (">=", 300.0),
}
"""What issue #4 asks for."""

MPE2_MISSING = "MPE2 not installed: pip install -e '.[bench]'"
"""Why the comparison with MPE2 is skipped when ``mpe2`` cannot be imported."""

STEPS = {("bcsr", 12): 1500, ("bcsr", 96): 300, ("mpe2", 12): 300, ("mpe2", 96): 10}
"""Steps timed per run: a few seconds each on a 2-core machine."""

RUNS = 5
"""Runs per measurement; the fastest counts."""


def _steps_per_s(make: Callable, agents: int, steps: int, seed: int = 0) -> float:
    """Random-action steps per second of the parallel env ``make()``."""
    env = make()
    env.reset(seed=seed)
    names = list(env.possible_agents)
    choices = env.action_space(names[0]).n
    actions = (
        np.random.default_rng(seed).integers(0, choices, size=(steps, agents)).tolist()
    )
    elapsed = 0.0
    for row in actions:
        if not env.agents:
            env.reset()
        step_actions = dict(zip(env.agents, row, strict=False))
        started = time.perf_counter()
        env.step(step_actions)
        elapsed += time.perf_counter() - started
    env.close()
    return steps / elapsed


def _bcsr(agents: int) -> Callable:
    from bcsr.world import bcsr_v1

    return lambda: bcsr_v1.parallel_env(subunits=agents, max_cycles=10**9)


def _mpe2(agents: int) -> Callable | None:
    try:
        from mpe2 import simple_spread_v3
    except ImportError:
        return None
    return lambda: simple_spread_v3.parallel_env(N=agents, max_cycles=10**9)


def bench_env(emit_json: bool = False) -> int:
    """Print the env figures; exit 1 if a goal is missed or cannot be measured.

    The comparison with MPE2 is skipped, not missed, if MPE2 is not installed.
    """
    figures: dict[str, float | None] = {}
    skipped: dict[str, str] = {}
    for agents in (12, 96):
        _steps_per_s(_bcsr(agents), agents, 50)  # warm caches first
        make_mpe2 = _mpe2(agents)
        if make_mpe2 is None and f"bcsr_steps_per_s_{agents}_over_mpe2" in GOALS:
            skipped[f"bcsr_steps_per_s_{agents}_over_mpe2"] = MPE2_MISSING
        ours_runs, theirs_runs = [], []
        for run in range(RUNS):  # alternated, so a slow spell of the machine hits both
            ours_runs.append(
                _steps_per_s(_bcsr(agents), agents, STEPS[("bcsr", agents)], run)
            )
            if make_mpe2 is not None:
                theirs_runs.append(
                    _steps_per_s(make_mpe2, agents, STEPS[("mpe2", agents)], run)
                )
        ours = max(ours_runs)
        theirs = max(theirs_runs) if theirs_runs else None
        figures[f"bcsr_steps_per_s_{agents}"] = ours
        figures[f"mpe2_steps_per_s_{agents}"] = theirs
        figures[f"bcsr_steps_per_s_{agents}_over_mpe2"] = (
            None if theirs is None else ours / theirs
        )
        if not emit_json:
            line = f"N = {agents:2d}: bcsr_v1 {ours:7.0f} steps/s"
            if theirs is None:
                line += "; MPE2 comparison skipped (not installed)"
            else:
                line += f", MPE2 simple_spread_v3 {theirs:6.1f} steps/s"
                line += f" ({ours / theirs:.1f}×)"
            print(line, flush=True)
    return report("env", figures, GOALS, emit_json, skipped)

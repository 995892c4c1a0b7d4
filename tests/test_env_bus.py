"""The env's bus backend against a real ``bcsr world --clock lockstep --serve``."""

import math

import msgpack
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from bcsr.agents import access, protocol
from bcsr.world import bcsr_v1
from bcsr.world.physics.parameters import SimulationParameters
from tests.runtime_helpers import PATIENCE_S, Bus, Collector


@pytest.fixture
def served(tmp_path):
    bus = Bus(tmp_path)
    bus.start_world("--clock", "lockstep", "--serve", "--subunits", "12")
    yield bus
    bus.close()


def bus_env(bus, **options):
    return bcsr_v1.parallel_env(
        backend="bus",
        connect=bus.endpoint,
        robot=bus.robot,
        timeout_s=PATIENCE_S,
        **options,
    )


def test_parallel_api_against_a_world_process(served):
    env = bus_env(served, align=True, failures={0: [5], 25: [3, 9]})
    parallel_api_test(env, num_cycles=60)
    env.close()


def _trajectory(env, seed):
    observations, _ = env.reset(seed=seed)
    states, rows = [env.state()], [np.array(list(observations.values()))]
    while env.agents:
        observations, rewards, terminations, truncations, infos = env.step(
            bcsr_v1.baseline_actions(observations)
        )
        states.append(env.state())
        rows.append(np.array([observations[agent] for agent in sorted(observations)]))
    return np.array(states), rows


def test_the_bus_gives_the_in_process_run_exactly(served):
    options = {"align": True, "jam": "auto", "failures": {0: [1], 40: [4, 8]}}
    over_the_bus = bus_env(served, max_cycles=150, **options)
    in_process = bcsr_v1.parallel_env(max_cycles=150, **options)
    for seed in (2, 7):  # two episodes on the same world process
        bus_states, bus_rows = _trajectory(over_the_bus, seed)
        local_states, local_rows = _trajectory(in_process, seed)
        assert bus_states.shape == local_states.shape
        assert np.abs(bus_states - local_states).max() <= 1e-9
        for ours, theirs in zip(bus_rows, local_rows, strict=True):
            assert np.abs(ours - theirs).max() <= 1e-9
    over_the_bus.close()
    # The env's resets (under world/ too) are its own to send: nothing was refused.
    assert (
        "refused a message"
        not in served.processes.children["world"].log_path.read_text()
    )


def test_the_corridor_over_the_bus_is_the_in_process_corridor(served):
    # The world was started for the open floor: the reset brings the arena.
    options = {"arena": "corridor", "start": "line", "max_cycles": 80}
    bus_states, _ = _trajectory(bus_env(served, **options), seed=4)
    local_states, _ = _trajectory(bcsr_v1.parallel_env(**options), seed=4)
    assert bus_states.shape == local_states.shape
    assert np.abs(bus_states - local_states).max() <= 1e-9


def test_the_reset_brings_the_start_and_the_robot(served):
    # The world was started soft, unplaced, with the default robot: the reset brings
    # all three.
    options = {
        "start_jammed": True,
        "rotation_deg": -60.0,
        "robot_params": {"wheg_traction_n": 1.4, "vibrating_friction_n": 0.9},
        "max_cycles": 60,
    }
    bus_states, _ = _trajectory(bus_env(served, **options), seed=5)
    local_states, _ = _trajectory(bcsr_v1.parallel_env(**options), seed=5)
    default_states, _ = _trajectory(bcsr_v1.parallel_env(max_cycles=60), seed=5)
    assert np.abs(bus_states - local_states).max() <= 1e-9
    assert bus_states[0, -4] == 1.0  # the jam level: jammed from the start
    heading = bus_states[0, 2]  # subunit 0's, placed whatever the seed
    # As the tracker sees it: within five of its standard deviations (1° each).
    seen_within = 5 * SimulationParameters().tracker_heading_noise_rad
    assert abs(math.remainder(heading - math.radians(-60.0), 2 * math.pi)) < seen_within
    assert np.abs(bus_states - default_states).max() > 1e-3  # and not the default


def test_the_world_counts_bad_resets_and_serves_on(served):
    env = bus_env(served, max_cycles=20)
    session = served.open()
    states = Collector(session, served.keys.state, protocol.decode_state)
    bad = [
        b"\x00garbage",
        msgpack.packb(
            {
                "v": protocol.PROTOCOL_VERSION,
                "kind": "reset",
                "seq": 0,
                "seed": 1,
                "max_ticks": 5,
            }
        ),
        msgpack.packb(
            {
                "v": protocol.PROTOCOL_VERSION,
                "kind": "reset",
                "seq": 5,
                "seed": -1,
                "max_ticks": 5,
                "failed": [],
            }
        ),
        msgpack.packb(
            {
                "v": protocol.PROTOCOL_VERSION,
                "kind": "reset",
                "seq": 5,
                "seed": 1,
                "max_ticks": 5,
                "failed": [12],
            }
        ),
        msgpack.packb(
            {
                "v": protocol.PROTOCOL_VERSION,
                "kind": "reset",
                "seq": 5,
                "seed": 1,
                "max_ticks": "x",
            }
        ),
        # Well formed, but not an episode this world can run.
        protocol.encode(
            protocol.ResetMessage(seq=5, seed=1, max_ticks=5, arena="moon")
        ),
        protocol.encode(
            protocol.ResetMessage(seq=5, seed=1, max_ticks=5, start="ring")
        ),
        protocol.encode(
            protocol.ResetMessage(seq=5, seed=1, max_ticks=5, corridor_width_m=-1.0)
        ),
    ]
    for payload in bad:
        session.put(served.keys.reset, payload)
    observations, _ = env.reset(seed=0)
    while env.agents:
        observations, *_ = env.step(bcsr_v1.baseline_actions(observations))
    frame = states.wait_for(lambda f: f.dropped >= len(bad), "the bad resets counted")
    assert frame.dropped >= len(bad)
    assert served.processes.children["world"].running()
    env.close()


def test_an_env_of_another_size_is_refused(served):
    env = bus_env(served, subunits=14)
    with pytest.raises(ValueError, match="14 subunits; this world has 12"):
        env.reset(seed=0)
    env.close()


def test_no_world_is_a_clear_error(tmp_path):
    bus = Bus(tmp_path)  # nobody listens on its endpoint
    with pytest.raises(ConnectionError, match="bcsr world"):
        bcsr_v1.parallel_env(
            backend="bus", connect=bus.endpoint, robot=bus.robot, timeout_s=1.0
        )


def test_a_world_that_dies_is_a_clear_error(served):
    env = bus_env(served, max_cycles=10_000)
    env.timeout_s = 1.0
    observations, _ = env.reset(seed=0)
    env._backend.timeout_s = 2.0
    served.processes.kill("world")
    with pytest.raises(TimeoutError, match="no state frame"):
        for _ in range(10_000):
            observations, *_ = env.step(bcsr_v1.baseline_actions(observations))
    env.close()


def test_a_script_that_never_closes_the_env_still_exits(served):
    import subprocess
    import sys

    script = (
        "from world import bcsr_v1\n"
        f"env = bcsr_v1.parallel_env(backend='bus', connect='{served.endpoint}', "
        f"robot='{served.robot}', max_cycles=5, timeout_s={PATIENCE_S})\n"
        "observations, _ = env.reset(seed=0)\n"
        "while env.agents:\n"
        "    observations, *_ = env.step(bcsr_v1.baseline_actions(observations))\n"
        "print('done')\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        timeout=PATIENCE_S,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "done"


@pytest.fixture
def impatient(tmp_path):
    """A serving world whose lockstep timeout is far shorter than a slow policy."""
    bus = Bus(tmp_path)
    bus.start_world(
        "--clock",
        "lockstep",
        "--serve",
        "--subunits",
        "12",
        "--lockstep-timeout",
        "0.05",
    )
    yield bus
    bus.close()


def test_a_slow_policy_does_not_change_the_run(impatient):
    import time

    def slow_baseline(observations, cycle):
        if cycle in (5, 6):
            time.sleep(0.3)  # a training update between two steps: the stimulus
        return bcsr_v1.baseline_actions(observations)

    runs = []
    for env in (bus_env(impatient, max_cycles=12), bcsr_v1.parallel_env(max_cycles=12)):
        observations, _ = env.reset(seed=1)
        states = [env.state()]
        while env.agents:
            observations, *_ = env.step(slow_baseline(observations, env.cycles))
            states.append(env.state())
        runs.append(np.array(states))
        env.close()
    assert np.abs(runs[0] - runs[1]).max() <= 1e-9


def test_the_world_ends_an_episode_whose_env_leaves(served):
    events = Collector(served.open(), served.keys.event, protocol.decode_event)
    env = bus_env(served, max_cycles=10**6)
    observations, _ = env.reset(seed=0)
    for _ in range(3):
        observations, *_ = env.step(bcsr_v1.baseline_actions(observations))
    env.close()
    ended = events.wait_for(lambda e: e.kind == "ended", "the episode's end")
    assert ended.kind == "ended"


def test_each_episode_starts_without_a_goal(served):
    session = served.open()
    states = Collector(session, served.keys.state, protocol.decode_state)
    env = bus_env(served, max_cycles=2)
    episodes = []
    for seed in range(6):
        observations, _ = env.reset(seed=seed)
        episodes.append(env._backend._episode)
        while env.agents:
            observations, *_ = env.step(bcsr_v1.baseline_actions(observations))
    last = episodes[-1]
    states.wait_for(lambda f: f.episode == last and f.goal is not None, "the last one")
    for episode in episodes:
        first = min(
            (f for f in states.messages if f.episode == episode), key=lambda f: f.seq
        )
        assert first.goal is None  # "none at frame 0", whatever came before
    env.close()


def test_the_bus_backend_runs_secured_with_its_own_role(tmp_path):
    """A world enforcing the access rules, an env with the env role's credentials."""
    bus = Bus(tmp_path)
    keys = access.generate(bus.robot, 12, tmp_path / "keys")
    try:
        bus.start_world(
            "--clock",
            "lockstep",
            "--serve",
            "--subunits",
            "12",
            "--credentials",
            str(keys[access.WORLD]),
        )
        secured = bus_env(bus, max_cycles=80, align=True, credentials=str(keys["env"]))
        bus_states, _ = _trajectory(secured, 4)
        local_states, _ = _trajectory(
            bcsr_v1.parallel_env(max_cycles=80, align=True), 4
        )
        assert np.abs(bus_states - local_states).max() <= 1e-9
        secured.close()
        # Without credentials the secure world does not let the env in.
        with pytest.raises(ConnectionError):
            bcsr_v1.parallel_env(
                backend="bus", connect=bus.endpoint, robot=bus.robot, timeout_s=2.0
            ).reset(seed=1)
    finally:
        bus.close()

"""The PettingZoo env: PettingZoo's own API tests, and what the env promises."""

import math

import numpy as np
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
)

from bcsr.launch.sim import run
from bcsr.world import bcsr_v1
from bcsr.world.env.observation import FIELDS, INDEX
from bcsr.world.physics.parameters import SimulationParameters
from bcsr.world.physics.tracker import Tracker
from bcsr.world.scenario import ScenarioOptions

CONFIGURATIONS = {
    "track": {},
    "track-align-jam": {"align": True, "jam": "auto"},
    "track-jam-always": {"jam": "always", "subunits": 16},
    "shape-line": {"shape": "line"},
    "shape-triangle": {"shape": "triangle", "subunits": 14},
    "corridor-line": {"arena": "corridor", "start": "line"},
    "failures": {"failures": {0: [3], 20: [0, 5], 40: 9}},
}


@pytest.mark.parametrize("name", CONFIGURATIONS)
def test_parallel_api(name):
    env = bcsr_v1.parallel_env(**CONFIGURATIONS[name])
    parallel_api_test(env, num_cycles=150)
    env.close()


@pytest.mark.parametrize("name", ["track", "shape-line", "failures"])
def test_parallel_seed(name):
    parallel_seed_test(
        lambda: bcsr_v1.parallel_env(max_cycles=120, **CONFIGURATIONS[name]),
        num_cycles=120,
    )


def test_max_cycles():
    max_cycles_test(bcsr_v1)


def test_aec_api():
    api_test(bcsr_v1.env(max_cycles=60), num_cycles=60)


def test_metadata_and_spaces():
    env = bcsr_v1.parallel_env(subunits=8)
    assert env.metadata["name"] == "bcsr_v1"
    assert env.possible_agents == [f"subunit_{i}" for i in range(8)]
    assert env.action_space("subunit_3").n == 3
    assert env.observation_space("subunit_3").shape == (len(FIELDS),)
    observations, _ = env.reset(seed=1)
    for agent, observation in observations.items():
        assert env.observation_space(agent).contains(observation)
    assert env.state().shape == env.state_space.shape == (8 * 8 + 4,)


def _turn(vectors, headings):
    """World-frame vectors turned into each subunit's (forward, left) frame."""
    cos, sin = np.cos(headings), np.sin(headings)
    return np.stack(
        [
            vectors[:, 0] * cos + vectors[:, 1] * sin,
            vectors[:, 1] * cos - vectors[:, 0] * sin,
        ],
        axis=1,
    )


def test_observation_is_what_the_subunit_sees():
    env = bcsr_v1.parallel_env(align=True, target_m=(1.0, 0.5))
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(15):
        before = env.state().reshape(-1)[: 8 * 12].reshape(12, 8)[:, :2].copy()
        actions = {agent: int(rng.integers(3)) for agent in env.agents}
        observations, *_ = env.step(actions)
    state = env.state()[: 8 * 12].reshape(12, 8)
    positions, headings = state[:, :2], state[:, 2]
    rows = np.array([observations[f"subunit_{i}"] for i in range(12)])
    centre = positions.mean(axis=0)
    alpha = math.atan2(0.5 - centre[1], 1.0 - centre[0])
    relative = np.angle(np.exp(1j * (headings - alpha)))
    np.testing.assert_allclose(
        rows[:, INDEX["relative_heading_rad"]], relative, atol=1e-12
    )
    np.testing.assert_allclose(
        rows[:, INDEX["target_distance_m"]],
        np.hypot(1.0 - positions[:, 0], 0.5 - positions[:, 1]),
    )
    velocity = _turn((positions - before) / 0.1, headings)
    np.testing.assert_allclose(
        rows[:, [INDEX["velocity_forward_mps"], INDEX["velocity_left_mps"]]],
        velocity,
        atol=1e-12,
    )
    for name, neighbour in (("previous", -1), ("next", 1)):
        offsets = positions[(np.arange(12) + neighbour) % 12] - positions
        np.testing.assert_allclose(
            rows[
                :,
                [
                    INDEX[f"{name}_neighbour_forward_m"],
                    INDEX[f"{name}_neighbour_left_m"],
                ],
            ],
            _turn(offsets, headings),
            atol=1e-12,
        )
        # Neighbours on the loop sit about one spacing (18 cm) apart.
        distances = np.hypot(*offsets.T)
        assert np.all((distances > 0.09) & (distances < 0.19))
    assert np.all(rows[:, INDEX["goal_received"]] == 1.0)
    assert np.all(rows[:, INDEX["shape_task"]] == 0.0)
    lifters = rows[
        :, [INDEX["lifters_vibrate"], INDEX["lifters_align"], INDEX["lifters_rock"]]
    ]
    assert np.all(lifters.sum(axis=1) == 1.0)


def test_first_observation_has_no_goal_and_no_velocity():
    env = bcsr_v1.parallel_env()
    observations, _ = env.reset(seed=0)
    rows = np.array(list(observations.values()))
    assert np.all(rows[:, INDEX["goal_received"]] == 0.0)
    assert np.all(rows[:, INDEX["velocity_forward_mps"]] == 0.0)
    assert all(bcsr_v1.baseline_action(row) == bcsr_v1.LIFT_ACTION for row in rows)


def test_shape_observation_offsets_to_the_desired_positions():
    env = bcsr_v1.parallel_env(shape="c")
    observations, _ = env.reset(seed=2)
    state = env.state()[: 8 * 12].reshape(12, 8)
    offsets = _turn(state[:, 6:8] - state[:, :2], state[:, 2])
    rows = np.array([observations[f"subunit_{i}"] for i in range(12)])
    np.testing.assert_allclose(
        rows[:, [INDEX["desired_forward_m"], INDEX["desired_left_m"]]],
        offsets,
        atol=1e-12,
    )
    assert np.all(rows[:, INDEX["shape_task"]] == 1.0)


@pytest.mark.parametrize(
    ("env_options", "sim_options"),
    [
        ({"align": True}, {"align": True}),
        ({"align": True, "jam": "auto"}, {"align": True, "jam": "auto"}),
        ({"shape": "triangle"}, {"shape": "triangle"}),
        (
            {"arena": "corridor", "start": "line", "max_cycles": 300},
            {"arena": "corridor", "start": "line", "max_time_s": 30.0},
        ),
        ({"failures": {0: [1, 6]}}, {"failed": (1, 6)}),
        ({"rotation_deg": -45, "align": True}, {"rotation_deg": -45.0, "align": True}),
    ],
    ids=["align", "align-jam", "shape", "corridor", "failed", "rotation"],
)
def test_baseline_reproduces_bcsr_sim(env_options, sim_options):
    seed = 3
    env = bcsr_v1.parallel_env(**env_options)
    observations, _ = env.reset(seed=seed)
    positions = [env.state()[: 8 * 12].reshape(12, 8)[:, :2]]
    while env.agents:
        observations, *_ = env.step(bcsr_v1.baseline_actions(observations))
        positions.append(env.state()[: 8 * 12].reshape(12, 8)[:, :2])
    history = run(ScenarioOptions(seed=seed, **sim_options)).history
    assert len(positions) == len(history)
    # The env's agents and state see what the tracker sees: sim's true poses plus
    # the tracker's error of each tick, drawn from the same seed.
    tracker = Tracker(12, SimulationParameters(), seed)
    for tick, (ours, true) in enumerate(
        zip(positions, history.positions_m, strict=True)
    ):
        theirs = true + tracker.position_error_m
        tracker.next_frame()
        assert np.abs(ours - theirs).max() <= 1e-9, f"tick {tick}"


def test_baseline_reaches_the_target_and_rewards_add_up_to_the_progress():
    env = bcsr_v1.parallel_env(align=True)
    observations, infos = env.reset(seed=0)
    start_distance = infos["subunit_0"]["distance_m"]
    total = 0.0
    while env.agents:
        observations, rewards, terminations, truncations, infos = env.step(
            bcsr_v1.baseline_actions(observations)
        )
        assert len(set(rewards.values())) == 1  # shared by the team
        total += rewards["subunit_0"]
    assert all(terminations.values()) and not any(truncations.values())
    assert env.cycles < env.max_cycles
    final = infos["subunit_0"]
    assert total == pytest.approx(start_distance - final["distance_m"], abs=1e-9)
    assert 0.0 <= final["normalised_alignment"] <= 1.0
    assert final["f_active"] == pytest.approx(1.0)


def test_baseline_beats_random_actions():
    def progress(policy, seed):
        env = bcsr_v1.parallel_env(align=True, max_cycles=150)
        observations, _ = env.reset(seed=seed)
        env.action_space("subunit_0").seed(seed)
        total = 0.0
        while env.agents:
            observations, rewards, *_ = env.step(policy(env, observations))
            total += next(iter(rewards.values()))
        return total

    def random_policy(env, observations):
        return {agent: env.action_space(agent).sample() for agent in observations}

    def baseline(env, observations):
        return bcsr_v1.baseline_actions(observations)

    for seed in range(2):
        assert progress(baseline, seed) > progress(random_policy, seed) + 0.1


def test_failures_remove_agents_and_stop_their_subunits():
    env = bcsr_v1.parallel_env(align=True, failures={0: [4], 10: [2, 7]})
    observations, _ = env.reset(seed=0)
    assert "subunit_4" not in env.agents and len(env.agents) == 11
    for step in range(1, 13):
        observations, rewards, terminations, truncations, infos = env.step(
            bcsr_v1.baseline_actions(observations)
        )
        dying = {"subunit_2", "subunit_7"} if step == 10 else set()
        assert {agent for agent, done in terminations.items() if done} == dying
        if step == 10:
            assert set(rewards) == set(terminations) and len(rewards) == 11
    assert sorted(env.agents) == sorted(
        f"subunit_{i}" for i in range(12) if i not in (2, 4, 7)
    )
    failed = env.state()[: 8 * 12].reshape(12, 8)[:, 5]
    assert failed.nonzero()[0].tolist() == [2, 4, 7]
    # f_active (eq 12) counts only the live subunits' share of the pulling.
    assert infos["subunit_0"]["f_active"] < 1.0


def test_jam_always_jams_within_the_papers_five_seconds():
    env = bcsr_v1.parallel_env(jam="always", max_cycles=60)
    observations, _ = env.reset(seed=0)
    while env.agents:
        observations, *_ = env.step(dict.fromkeys(env.agents, bcsr_v1.LIFT_ACTION))
    level = observations["subunit_0"][INDEX["jam_level"]]
    assert level == pytest.approx(1.0)
    never = bcsr_v1.parallel_env(jam="never", max_cycles=60)
    observations, _ = never.reset(seed=0)
    while never.agents:
        observations, *_ = never.step(dict.fromkeys(never.agents, bcsr_v1.LIFT_ACTION))
    assert observations["subunit_0"][INDEX["jam_level"]] == 0.0


def test_rgb_array_render():
    env = bcsr_v1.parallel_env(render_mode="rgb_array", failures={0: [0]})
    env.reset(seed=0)
    env.step(dict.fromkeys(env.agents, 2))
    picture = env.render()
    assert picture.shape == (480, 480, 3) and picture.dtype == np.uint8
    colours = {tuple(c) for c in picture.reshape(-1, 3)[::7].tolist()}
    assert (255, 255, 255) in colours  # the floor
    assert (40, 110, 220) in colours  # a subunit pulling forward
    assert (90, 90, 90) in colours  # the failed subunit


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"n_subunit": 12, "colour": "red"}, "colour, n_subunit"),
        ({"task": "shape"}, "task"),
        ({"arena": "swim"}, "arena"),
        ({"jam": "sometimes"}, "jam"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"subunits": 3}, "subunits"),
        ({"subunits": 12.5}, "subunits"),
        ({"shape": "star"}, "shape"),
        ({"start_jammed": 1}, "start_jammed"),
        ({"corridor_width_m": "wide"}, "corridor_width_m"),
        ({"na_desired": 2.0}, "na_desired"),
        ({"robot_params": {"wheg_speed_mps": -1.0}}, "wheg_speed_mps"),
        ({"robot_params": {"wheg_speed": 0.05}}, "wheg_speed"),
        ({"robot_params": {"subunit_count": 8}}, "subunit_count"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"target_m": "far"}, "target_m"),
        ({"target_m": (1.0, math.nan)}, "target"),
        ({"failures": {3: [12]}}, "failures"),
        ({"failures": {-1: [2]}}, "failures"),
        ({"failures": {3: [2], 5: [2]}}, "failures"),
        ({"failures": [2, 3]}, "failures"),
        ({"backend": "ros"}, "backend"),
        ({"rotation_deg": "north"}, "rotation_deg"),
        ({"rotation_deg": math.inf}, "rotation_deg"),
        ({"rotation_deg": True}, "rotation_deg"),
    ],
)
def test_invalid_options_are_named(options, named):
    with pytest.raises(ValueError, match=named):
        bcsr_v1.parallel_env(**options)


def test_invalid_actions_are_refused():
    env = bcsr_v1.parallel_env()
    env.reset(seed=0)
    actions = dict.fromkeys(env.agents, 1)
    with pytest.raises(ValueError, match="subunit_3"):
        env.step({**actions, "subunit_3": 5})
    with pytest.raises(ValueError, match="no action for subunit_0"):
        env.step({agent: 1 for agent in env.agents[1:]})
    with pytest.raises(ValueError, match="subunit_99"):
        env.step({**actions, "subunit_99": 1})
    for bad in (True, 1.0, "1", None, -1):
        with pytest.raises(ValueError, match="subunit_5"):
            env.step({**actions, "subunit_5": bad})
    env.step({agent: np.int64(2) for agent in env.agents})  # numpy's ints are fine


def test_a_rotation_places_every_episode():
    env = bcsr_v1.parallel_env(rotation_deg=120.0)
    for seed in (0, 7, 2**62):
        env.reset(seed=seed)
        heading = env.state()[2]  # subunit 0's heading, as the tracker sees it
        seen_within = 5 * SimulationParameters().tracker_heading_noise_rad
        assert abs(math.remainder(heading - math.radians(120.0), 2 * math.pi)) < (
            seen_within
        )
    assert env._scenario.rotation_deg == 120.0
    # Without it, each seed turns the robot its own way.
    drawn = bcsr_v1.parallel_env()
    headings = set()
    for seed in (0, 7):
        drawn.reset(seed=seed)
        headings.add(round(float(drawn.state()[2]), 6))
    assert len(headings) == 2


def test_seeds_span_what_the_bus_carries():
    env = bcsr_v1.parallel_env()
    env.reset(seed=2**62)
    for bad in (-1, 2**62 + 1, 1.5):
        with pytest.raises(ValueError, match="seed"):
            env.reset(seed=bad)


def test_readme_example_runs_and_prints_its_table():
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    block = readme.split("<!-- example: env -->")[1].split("<!-- end example -->")[0]
    script = block.split("```python\n")[1].split("```")[0]
    result = subprocess.run(
        [sys.executable, "-c", script],
        cwd=root,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    rows = result.stdout.strip().splitlines()
    assert rows[0].split()[0] == "policy" and len(rows) == 7
    assert all(row.endswith("True") for row in rows[1:4])  # the controller arrives
    assert all(row.endswith("False") for row in rows[4:])  # random actions do not


def test_human_render_without_a_display_is_a_clear_error():
    import os
    import subprocess
    import sys

    result = subprocess.run(
        [
            sys.executable,
            "-c",
            "from world import bcsr_v1; bcsr_v1.parallel_env(render_mode='human')",
        ],
        env={**os.environ, "MPLBACKEND": "agg"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode != 0
    assert "render_mode 'human' needs a display" in result.stderr


def test_registered_with_pettingzoo():
    import pettingzoo

    from bcsr.world.env import REGISTERED_ID

    if not hasattr(pettingzoo, "make"):
        pytest.skip("this PettingZoo has no registry")
    env = pettingzoo.make("parallel", REGISTERED_ID, subunits=8)
    assert isinstance(env, bcsr_v1.BcsrEnv)
    assert env.max_cycles == 3000 and len(env.possible_agents) == 8
    assert pettingzoo.make("aec", REGISTERED_ID).unwrapped.metadata["name"] == "bcsr_v1"


def _centre_distance_m(state: np.ndarray, subunits: int) -> float:
    rows = state[: 8 * subunits].reshape(subunits, 8)
    target = state[-2:]
    return float(np.hypot(*(rows[:, :2].mean(axis=0) - target)))


def _shape_rms_m(state: np.ndarray, subunits: int) -> float:
    rows = state[: 8 * subunits].reshape(subunits, 8)
    return float(np.sqrt(np.mean(np.sum((rows[:, :2] - rows[:, 6:8]) ** 2, axis=1))))


@pytest.mark.parametrize(
    ("options", "measure"),
    [({}, _centre_distance_m), ({"shape": "line"}, _shape_rms_m)],
    ids=["track", "shape"],
)
def test_reward_is_the_progress_measured_from_the_state(options, measure):
    # Random actions move the robot both ways: the reward must follow, sign and all.
    env = bcsr_v1.parallel_env(max_cycles=200, **options)
    observations, _ = env.reset(seed=1)
    rng = np.random.default_rng(3)
    before = measure(env.state(), 12)
    rewards, progress = [], []
    while env.agents:
        actions = {agent: int(rng.integers(3)) for agent in env.agents}
        _, reward, *_ = env.step(actions)
        after = measure(env.state(), 12)
        rewards.append(next(iter(reward.values())))
        progress.append(before - after)
        before = after
    np.testing.assert_allclose(rewards, progress, atol=1e-12)
    assert min(progress) < -1e-5 < 1e-5 < max(progress)  # away and toward both seen

"""One scenario vocabulary: the CLI, the env and the processes' argv agree."""

import argparse
import json
import math
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bcsr.world import bcsr_v1
from bcsr.world.physics.arenas.corridor import DEFAULT_WIDTH_M, Corridor
from bcsr.world.physics.simulation import initial_rotation_rad
from bcsr.world.scenario import ScenarioOptions, build_arena, build_simulation
from bcsr.world.scenario_arguments import (
    TASK_FIELDS,
    WORLD_FIELDS,
    add_scenario_arguments,
    add_world_arguments,
    scenario_argv,
    scenario_from_arguments,
)

BCSR = [sys.executable, "-m", "bcsr.launch"]


def parse(argv: list[str], world_only: bool = False) -> ScenarioOptions:
    parser = argparse.ArgumentParser()
    (add_world_arguments if world_only else add_scenario_arguments)(parser)
    return scenario_from_arguments(parser.parse_args(argv))


finite = st.floats(-5.0, 5.0, allow_nan=False)


@st.composite
def scenarios(draw: st.DrawFn) -> ScenarioOptions:
    subunits = draw(st.integers(6, 40).map(lambda n: 2 * (n // 2)))
    return ScenarioOptions(
        subunits=subunits,
        target_m=draw(st.none() | st.tuples(finite, finite)),
        align=draw(st.booleans()),
        jam=draw(st.sampled_from(("never", "auto", "always"))),
        start_jammed=draw(st.booleans()),
        rock=draw(st.sampled_from((None, True, False))),
        arena=draw(st.sampled_from(("open", "corridor", "cube", "cylinder"))),
        corridor_width_m=draw(st.floats(0.05, 2.0)),
        shape=draw(st.sampled_from((None, "circle", "line", "c", "triangle"))),
        failed=tuple(draw(st.sets(st.integers(0, subunits - 1), max_size=3))),
        seed=draw(st.integers(0, 2**62)),
        rotation_deg=draw(st.none() | st.floats(allow_nan=False, allow_infinity=False)),
        start=draw(st.sampled_from(("circle", "line"))),
        cost=draw(st.sampled_from(("linearised", "exact"))),
        na_desired=draw(st.floats(0.01, 1.0)),
        max_time_s=draw(st.floats(0.1, 1e6)),
    )


@settings(max_examples=200, deadline=None)
@given(scenarios())
def test_argv_gives_the_same_scenario_back(options):
    assert parse(scenario_argv(options, WORLD_FIELDS + TASK_FIELDS)) == options


@settings(max_examples=50, deadline=None)
@given(scenarios())
def test_the_world_gets_the_world_part(options):
    world = parse(scenario_argv(options, WORLD_FIELDS), world_only=True)
    for name in WORLD_FIELDS:
        assert getattr(world, name) == getattr(options, name)


def test_rotation_round_trips_from_the_command_line():
    options = parse(["--rotation", "-30.5", "--seed", "4"])
    assert options.rotation_deg == -30.5 and options.seed == 4
    argv = scenario_argv(options, WORLD_FIELDS)
    assert "--rotation=-30.5" in argv  # FLAG=VALUE: a negative angle is no flag
    assert parse(argv) == options
    assert parse([]).rotation_deg is None
    assert not any(flag.startswith("--rotation") for flag in scenario_argv(
        ScenarioOptions(), WORLD_FIELDS + TASK_FIELDS
    ))  # fmt: skip


def _subunit_0_heading(options: ScenarioOptions) -> float:
    return float(build_simulation(options).state().headings_rad[0])


def _same_angle(a: float, b: float) -> bool:
    return abs(math.remainder(a - b, 2.0 * math.pi)) <= 1e-9


def test_rotation_places_the_robot_whatever_the_seed():
    for seed in (0, 1, 2**62):
        placed = ScenarioOptions(seed=seed, rotation_deg=37.5)
        assert _same_angle(_subunit_0_heading(placed), math.radians(37.5))
        # Without it, the seed turns the robot, as before.
        drawn = ScenarioOptions(seed=seed)
        assert _same_angle(_subunit_0_heading(drawn), initial_rotation_rad(seed))
    assert _same_angle(
        _subunit_0_heading(ScenarioOptions(rotation_deg=-90)), -math.pi / 2
    )


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "north", True])
def test_a_rotation_must_be_a_finite_number(bad):
    with pytest.raises(ValueError, match="rotation must be a finite number"):
        ScenarioOptions(rotation_deg=bad)


def test_the_corridor_owns_its_width():
    assert ScenarioOptions().corridor_width_m == DEFAULT_WIDTH_M == Corridor().width_m
    arena = build_arena(ScenarioOptions(arena="corridor", corridor_width_m=0.3))
    assert arena.width_m == 0.3
    # Other arenas take no width: setting one changes nothing there.
    assert build_arena(ScenarioOptions(corridor_width_m=0.3)).walls() == []


def test_robot_params_reach_the_physics(tmp_path):
    stronger = ScenarioOptions(robot_params={"wheg_traction_n": 1.8})
    assert build_simulation(stronger).robot_parameters.wheg_traction_n == 1.8
    assert build_simulation(ScenarioOptions()).robot_parameters.wheg_traction_n == 1.6


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"wheg_traction": 1.0}, "unknown robot parameter wheg_traction"),
        ({"wheg_traction_n": -1.0}, "wheg_traction_n must be a positive number"),
        ({"subunit_count": 8}, "the count is subunits"),
        ({"subunit_radius_m": 0.2}, "wider than their spacing"),
        ({"stowed_load_share": -0.1}, "stowed_load_share must be a positive number"),
        ({"motor_variation": 0.7}, "motor_variation must stay below 0.5"),
        ({"wheg_spokes": 4.5}, "wheg_spokes must be a whole number"),
    ],
)
def test_bad_robot_params_are_named(params, message):
    with pytest.raises(ValueError, match=message):
        ScenarioOptions(robot_params=params)


def sim(*flags: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*BCSR, "sim", "--max-time", "8", "--json", *flags],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_robot_params_file_for_sim_and_env(tmp_path):
    toml = tmp_path / "robot.toml"
    toml.write_text("wheg_traction_n = 1.4\nvibrating_friction_n = 1.0\n")
    as_json = tmp_path / "robot.json"
    as_json.write_text(
        json.dumps({"wheg_traction_n": 1.4, "vibrating_friction_n": 1.0})
    )
    default = json.loads(sim().stdout)
    slower = json.loads(sim("--robot-params", str(toml)).stdout)
    assert slower == json.loads(sim("--robot-params", str(as_json)).stdout)
    assert slower["final_distance_m"] > default["final_distance_m"]
    # The env takes the same file, or the same values.
    for params in (str(toml), {"wheg_traction_n": 1.4, "vibrating_friction_n": 1.0}):
        env = bcsr_v1.parallel_env(robot_params=params)
        env.reset(seed=0)
        assert env._scenario.robot.wheg_traction_n == 1.4


@pytest.mark.parametrize(
    ("text", "suffix", "message"),
    [
        ("wheg_speed = 0.03\n", ".toml", "unknown robot parameter wheg_speed"),
        ("wheg_speed_mps = 'fast'\n", ".toml", "must be numbers"),
        ("wheg_speed_mps = \n", ".toml", "not valid TOML"),
        ("[1, 2]", ".json", "must hold a table"),
        ('{"wheg_speed_mps": 0}', ".json", "wheg_speed_mps must be a positive"),
    ],
)
def test_bad_robot_params_file_exits_2(tmp_path, text, suffix, message):
    path = tmp_path / f"robot{suffix}"
    path.write_text(text)
    result = sim("--robot-params", str(path))
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_missing_robot_params_file_exits_2(tmp_path):
    result = sim("--robot-params", str(tmp_path / "nowhere.toml"))
    assert result.returncode == 2 and "cannot read" in result.stderr


def test_jam_flag_alone_means_auto_and_takes_a_mode():
    assert parse(["--jam"]).jam == "auto"
    assert parse(["--jam", "always"]).jam == "always"
    assert parse([]).jam == "never"


def test_launch_passes_the_robot_params_to_every_process(tmp_path):
    # Lockstep through real processes gives the in-process run: with the same file.
    params = tmp_path / "robot.toml"
    params.write_text("wheg_traction_n = 1.4\n")
    flags = ["--max-time", "3", "--robot-params", str(params), "--json"]
    launched = subprocess.run(
        [*BCSR, "launch", "--clock", "lockstep", *flags],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert launched.returncode == 0, launched.stderr
    summary = json.loads(launched.stdout.splitlines()[-1])
    in_process = json.loads(
        sim("--robot-params", str(params), "--max-time", "3").stdout
    )
    default = json.loads(sim("--max-time", "3").stdout)
    assert summary["final_distance_m"] == in_process["final_distance_m"]
    assert summary["final_distance_m"] != default["final_distance_m"]


@pytest.mark.parametrize(
    "options",
    [
        {"max_time_s": 1e308},
        {"max_time_s": math.nan},
        {"target_m": (1.7e308, 0.0)},
        {"target_m": (0.0, -1001.0)},
        {"corridor_width_m": 1e9},
    ],
)
def test_scenario_options_refuse_what_the_flags_refuse(options):
    """The bounds live in ScenarioOptions, so the env's options and a world's reset
    are held to them as the command line is."""
    with pytest.raises(ValueError):
        ScenarioOptions(**options)

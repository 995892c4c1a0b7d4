"""Simulation parameters set per scenario: checked, applied, and passed on."""

import argparse
import json

import pytest

from bcsr.launch.experiments.run import PlanError, run_experiment
from bcsr.world.scenario import ScenarioOptions, build_simulation
from bcsr.world.scenario_arguments import (
    WORLD_FIELDS,
    add_world_arguments,
    robot_params_argv,
    scenario_argv,
    scenario_from_arguments,
)


def test_simulation_params_reach_the_physics() -> None:
    options = ScenarioOptions(
        simulation_params={"solver_iterations": 40.0, "collision_slop_m": 0.002}
    )
    simulation = build_simulation(options)
    assert simulation.space.iterations == 40
    assert simulation.space.collision_slop == 0.002
    assert options.integration.solver_iterations == 40  # a whole number, from 40.0
    assert options.simulation.solver_iterations == 25  # the base, as it was
    assert ScenarioOptions().integration == ScenarioOptions().simulation


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"solver_iteration": 10}, "unknown simulation parameter solver_iteration; "
         "known: physics_substeps, solver_iterations"),
        ({"a": 1, "b": 2}, "unknown simulation parameters a, b"),
        ({"control_period_s": 0.2}, "unknown simulation parameter control_period_s"),
        ({"physics_substeps": 2.5}, "physics_substeps must be a whole number"),
        ({"physics_substeps": 0}, "must be >= 1"),
        ({"collision_slop_m": -1.0}, "collision_slop_m must be >= 0"),
        ({"collision_slop_m": True}, "collision_slop_m must be a number"),
    ],
)  # fmt: skip
def test_bad_simulation_params_are_named(params, message) -> None:
    with pytest.raises(ValueError, match=message):
        ScenarioOptions(simulation_params=params)


def test_the_world_reads_the_file_it_is_given(tmp_path) -> None:
    options = ScenarioOptions(
        simulation_params={"solver_iterations": 30},
        robot_params={"wheg_traction_n": 1.5},
    )
    argv = scenario_argv(options, WORLD_FIELDS) + robot_params_argv(options, tmp_path)
    assert "--simulation-params" in argv and "--robot-params" in argv
    assert json.loads((tmp_path / "simulation_params.json").read_text()) == {
        "solver_iterations": 30
    }
    parser = argparse.ArgumentParser()
    add_world_arguments(parser)
    world = scenario_from_arguments(parser.parse_args(argv))
    assert world.integration.solver_iterations == 30
    assert world.robot.wheg_traction_n == 1.5
    assert robot_params_argv(ScenarioOptions(), tmp_path) == []


def test_an_experiment_runs_every_trial_with_the_overrides(tmp_path) -> None:
    findings, interrupted = run_experiment(
        "shapes", 1, 0, True, tmp_path, workers=1,
        robot_params={"motor_variation": 0.05},
        simulation_params={"solver_iterations": 30},
    )  # fmt: skip
    assert not interrupted
    outcomes = [
        json.loads(line)
        for line in (tmp_path / "outcomes.jsonl").read_text().splitlines()
    ]
    assert len(outcomes) == 4
    for outcome in outcomes:
        assert outcome["error"] is None
        options = outcome["trial"]["options"]
        assert options["simulation_params"] == {"solver_iterations": 30}
        assert options["robot_params"] == {"motor_variation": 0.05}
    assert findings.settings["parameters changed"] == (
        "motor_variation = 0.05, solver_iterations = 30"
    )


def test_an_override_the_options_refuse_plans_nothing(tmp_path) -> None:
    with pytest.raises(PlanError, match="experiment shapes: .*whole number"):
        run_experiment(
            "shapes", 1, 0, True, tmp_path, simulation_params={"solver_iterations": 0.5}
        )
    assert not (tmp_path / "outcomes.jsonl").exists()

"""Arenas and tasks: scenery is where it should be, instruments read real forces."""

import numpy as np
import pytest

from bcsr.launch.sim import run
from bcsr.world.physics.arenas import ARENAS, make_arena
from bcsr.world.physics.arenas.load_cell import LOAD_CELL_STIFFNESS_N_PER_M
from bcsr.world.physics.parameters import RobotParameters
from bcsr.world.physics.simulation import Simulation
from bcsr.world.scenario import ScenarioOptions, build


@pytest.mark.parametrize("name", sorted(ARENAS))
def test_every_arena_builds_and_steps(name: str) -> None:
    simulation = Simulation(arena=name)
    state = simulation.step(np.zeros(12, dtype=int), np.zeros(12, dtype=bool))
    assert state.time_s == pytest.approx(0.1)
    assert np.isfinite(state.positions_m).all()


def test_unknown_arena_or_option_is_an_error_that_names_it() -> None:
    with pytest.raises(ValueError, match="swamp"):
        make_arena("swamp")
    with pytest.raises(ValueError, match="corridor"):
        make_arena("corridor", widht_m=0.3)


def test_corridor_is_narrower_than_the_robot_and_blocks_it() -> None:
    arena = make_arena("corridor", width_m=0.4)
    robot_width = RobotParameters().loop_length_m / np.pi
    assert arena.width_m < robot_width
    # Without rocking and soft, a circle pushing straight in stays outside the exit.
    result = run(ScenarioOptions(arena="corridor", rock=False, max_time_s=20.0))
    xs = np.array(result.history.positions_m)[:, :, 0]
    assert xs.max() < arena.exit_x_m


def test_load_cell_reads_the_tether_tension() -> None:
    simulation = Simulation(arena="cube")
    arena = simulation.arena
    assert simulation.state().readouts["load_cell_force_n"] == pytest.approx(
        0.0, abs=1e-9
    )
    # Pull the object 2 cm away from the anchor by hand: the reading is k × stretch.
    arena.object.position = (arena.object_position_m[0] - 0.02, 0.0)
    reading = arena.readouts(simulation.parameters.physics_step_s)["load_cell_force_n"]
    assert reading == pytest.approx(LOAD_CELL_STIFFNESS_N_PER_M * 0.02, rel=1e-6)


def test_compression_plates_read_force_only_in_contact() -> None:
    simulation = Simulation(arena="plates")
    plates = simulation.arena
    idle = np.zeros(12, dtype=int)
    state = simulation.step(idle, np.zeros(12, dtype=bool))
    assert state.readouts["plate_force_n"] == 0.0
    plates.plate_speed_mps = 0.05
    forces = []
    for _ in range(60):
        forces.append(
            simulation.step(idle, np.zeros(12, dtype=bool)).readouts["plate_force_n"]
        )
    assert plates.gap_m < plates.initial_gap_m - 0.25
    assert max(forces) > 0.5


@pytest.mark.parametrize("subunits", [6, 7, 24, 96])
def test_any_loop_size_builds_closed(subunits: int) -> None:
    simulation = Simulation(RobotParameters(subunit_count=subunits))
    positions = simulation.state().positions_m
    spacing = np.linalg.norm(positions - np.roll(positions, 1, axis=0), axis=1)
    assert spacing.max() <= RobotParameters().subunit_spacing_m + 1e-9
    assert np.allclose(positions.mean(axis=0), 0.0, atol=1e-9)


def test_line_start_is_two_back_to_back_rows() -> None:
    simulation = Simulation(start="line")
    state = simulation.state()
    headings = np.round(np.degrees(state.headings_rad)) % 360
    # Five subunits face +y, five face −y, and the two tips face along the line.
    assert sorted(np.unique(headings, return_counts=True)[1]) == [1, 1, 5, 5]


def test_failed_subunits_never_drive() -> None:
    simulation, _ = build(ScenarioOptions(failed=(0, 1)))
    start = simulation.state().positions_m
    eta = np.zeros(12, dtype=int)
    eta[:2] = 1
    state = simulation.step(eta, np.zeros(12, dtype=bool))
    assert np.abs(state.positions_m - start).max() < 1e-9


def test_shape_task_forms_a_circle_from_a_circle() -> None:
    summary = run(ScenarioOptions(shape="circle", max_time_s=30.0)).summary
    assert summary["reached"] is True
    assert summary["final_shape_rms_m"] < 0.02


@pytest.mark.parametrize("shape", ["line", "c", "triangle"])
def test_shape_task_forms_each_shape_from_a_circle(shape: str) -> None:
    result = run(ScenarioOptions(shape=shape, max_time_s=200.0))
    rms = result.history.metrics["shape_rms_m"]
    assert rms[0] > 0.09  # a circle is far from the shape
    assert result.summary["reached"] is True
    assert result.summary["final_shape_rms_m"] < 0.05

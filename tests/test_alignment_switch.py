"""Algorithm 1's alignment switch at any size: ``na_threshold`` (issue #12, item 6).

What is checked:

- the two ends of the scale are the geometry they claim: ``CIRCLE_ALIGNMENT`` is the
  NA, eq (7), of the circle built by ``bcsr.world.physics.layout`` averaged over its
  rotation (2/π, at every N), and ``line_alignment(N)`` is the NA of the loop that
  ``layout.line_turning`` flattens, with its rows facing ±t̂ ((N − 2)/N);
- ``na_threshold(NA_desired, 12)`` is NA_desired bit for bit (the paper's 0.8 and 0.75
  among them), and ``alignment_scale(12)`` is 1;
- the values are sensible from N = 6 to 96: the threshold lies between 2/π and
  NA_desired, below the line's NA, rises with N up to 12 and falls after it, rises with
  NA_desired, and no size under 6 is accepted;
- ``algorithm1_mode`` switches at ``na_threshold(NA_desired, N)`` with N the number of
  headings;
- in the model, an aligned tracking run with Algorithm 1's jamming (the scenario's
  ``align`` and ``jam="auto"``) reaches the switch within 120 s at N = 6, 12, 24, 48
  and 96: lifters stop driving and the robot jams.
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bcsr.agents import paper
from bcsr.world.coordinator.algorithm1 import (
    CIRCLE_ALIGNMENT,
    TrackingOptions,
    algorithm1_mode,
    alignment_scale,
    line_alignment,
    na_threshold,
    normalised_alignment_of,
)
from bcsr.world.physics import layout
from bcsr.world.physics.parameters import RobotParameters
from bcsr.world.runtime.local import control_loop
from bcsr.world.scenario import ScenarioOptions, build

SIZES = range(6, 97)
EVEN_SIZES = range(6, 97, 2)
desired = st.floats(0.01, 1.0)


# --- the geometry the scale is built on -----------------------------------------------


@pytest.mark.parametrize("n", [6, 7, 12, 20, 48, 96])
def test_circle_alignment_is_the_circles_na_over_its_rotation(n):
    parameters = RobotParameters(subunit_count=n)
    circle = layout.build_layout(parameters, layout.circle_turning(parameters))
    alphas = np.linspace(0.0, 2.0 * math.pi, 3600, endpoint=False)
    mean = np.mean(
        [normalised_alignment_of(circle.subunit_headings_rad, a) for a in alphas]
    )
    assert mean == pytest.approx(CIRCLE_ALIGNMENT, abs=1e-6)
    assert CIRCLE_ALIGNMENT == pytest.approx(2.0 / math.pi, abs=0.0)


@pytest.mark.parametrize("n", EVEN_SIZES)
def test_line_alignment_is_the_flattened_loops_na(n):
    parameters = RobotParameters(subunit_count=n)
    line = layout.build_layout(parameters, layout.line_turning(parameters))
    headings = line.subunit_headings_rad
    # Subunit 0 sits in a row (each tip is a quarter of the loop away): the rows face
    # ±t̂ when t̂ is its heading.
    na = normalised_alignment_of(headings, float(headings[0]))
    assert na == pytest.approx(line_alignment(n), abs=1e-12)
    # Counted directly: all but the two side-on tips face ±t̂.
    facing = np.abs(np.cos(headings - headings[0])) > 1.0 - 1e-9
    side_on = np.abs(np.cos(headings - headings[0])) < 1e-9
    assert (facing.sum(), side_on.sum()) == (n - 2, 2)


# --- the scale at N = 12 and elsewhere ------------------------------------------------


@given(d=desired)
def test_the_prototype_keeps_na_desired_exactly(d):
    assert na_threshold(d, paper.SUBUNIT_COUNT_PROTOTYPE) == d


def test_the_papers_values_map_to_themselves_at_12():
    assert alignment_scale(12) == 1.0
    for d in (
        paper.NORMALISED_ALIGNMENT_DESIRED_SIMULATION,
        paper.NORMALISED_ALIGNMENT_DESIRED_EXPERIMENT,
    ):
        assert na_threshold(d, 12) == d
    assert na_threshold(TrackingOptions().na_desired, 12) == 0.8


def test_the_scale_is_the_smaller_of_geometry_and_the_soft_loop():
    geometric = [
        (line_alignment(n) - CIRCLE_ALIGNMENT) / (line_alignment(12) - CIRCLE_ALIGNMENT)
        for n in SIZES
    ]
    soft = [(12 / n) ** 2 for n in SIZES]
    scale = [alignment_scale(n) for n in SIZES]
    assert scale == [min(g, s) for g, s in zip(geometric, soft, strict=True)]
    assert all(0.0 < s <= 1.0 for s in scale)
    assert [n for n, s in zip(SIZES, scale, strict=True) if s == 1.0] == [12]


@given(d=desired)
def test_the_threshold_lies_between_the_circle_and_na_desired(d):
    low, high = sorted((d, CIRCLE_ALIGNMENT))
    for n in SIZES:
        assert low - 1e-12 <= na_threshold(d, n) <= high + 1e-12


def test_the_papers_threshold_at_every_size():
    thresholds = {n: na_threshold(0.8, n) for n in SIZES}
    # Below the most a stretched loop of N aligns, above the circle's 2/π.
    assert all(CIRCLE_ALIGNMENT < t < line_alignment(n) for n, t in thresholds.items())
    rising = [thresholds[n] for n in range(6, 13)]
    falling = [thresholds[n] for n in range(12, 97)]
    assert rising == sorted(rising) and len(set(rising)) == len(rising)
    assert falling == sorted(falling, reverse=True)
    assert len(set(falling)) == len(falling)
    # The values the docstring states.
    stated = {6: 0.66, 8: 0.73, 10: 0.77, 12: 0.80, 16: 0.73, 20: 0.70, 24: 0.68}
    stated |= {48: 0.65, 96: 0.64}
    assert {n: round(thresholds[n], 2) for n in stated} == stated


@given(a=desired, b=desired)
def test_the_threshold_rises_with_na_desired(a, b):
    a, b = sorted((a, b))
    for n in (6, 9, 12, 17, 40, 96):
        assert na_threshold(a, n) <= na_threshold(b, n) + 1e-15


@pytest.mark.parametrize("n", [0, 1, 5])
def test_a_loop_under_six_is_refused(n):
    with pytest.raises(ValueError, match="at least 6"):
        na_threshold(0.8, n)


@given(
    xs=st.lists(st.floats(-10.0, 10.0), min_size=6, max_size=48),
    alpha=st.floats(-10.0, 10.0),
    d=desired,
    jam=st.booleans(),
)
def test_algorithm1_switches_at_the_scaled_threshold(xs, alpha, d, jam):
    na = normalised_alignment_of(xs, alpha)
    aligned = na >= na_threshold(d, len(xs))
    options = TrackingOptions(align=True, jam=jam, na_desired=d)
    mode = algorithm1_mode(xs, alpha, options, jammed_already=False)
    assert mode.lifters == ("vibrate" if aligned else "align")
    assert mode.jam is (jam and aligned)


# --- in the model ---------------------------------------------------------------------


@pytest.mark.parametrize("n", [6, 12, 24, 48, 96])
def test_an_aligned_run_reaches_the_switch_and_jams(n):
    """Before the scaling a loop of 20 or more never reached 0.8 and never jammed."""
    options = ScenarioOptions(subunits=n, align=True, jam="auto", max_time_s=120.0)
    simulation, task = build(options)
    threshold = na_threshold(options.na_desired, n)
    seen = []

    def coordinate(state):
        status = task.update(state)
        seen.append((status.metrics["normalised_alignment"], status.goal))
        # The switch ends the run here: stop at the first tick that jams.
        return dataclasses.replace(status, done=status.done or status.goal.jam)

    ticks = round(options.max_time_s / options.simulation.control_period_s)
    control_loop(simulation, coordinate, ticks)
    alignment = [na for na, _ in seen]
    goals = [goal for _, goal in seen]
    switched = next((k for k, goal in enumerate(goals) if goal.jam), None)
    assert switched is not None, (
        f"N = {n}: NA peaked at {max(alignment):.3f}, switch at {threshold:.3f}"
    )
    assert alignment[switched] >= threshold
    assert all(na < threshold for na in alignment[:switched])
    assert all(goal.lifters == "align" for goal in goals[:switched])
    assert goals[switched].lifters == "vibrate"

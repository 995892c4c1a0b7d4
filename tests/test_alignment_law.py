"""Alignment, Algorithm 1 and the subunit's tracking decision.

What is checked:

- ``bcsr.agents.alignment``: ``normalised_alignment`` is mean |cos x| (eq 7), 1 when all
  subunits face ±t̂, 0 when all are side-on, takes any iterable (list, tuple,
  generator) and raises on no subunits;
  ``rocking_eta`` has period 5 s (0.2 Hz) and is +1 in the first half of each period,
  −1 in the second; ``lifter_eta`` gives 0 for "vibrate", +1 for "align" and the
  rocking η for "rock"; all three return plain ``int``.
- ``bcsr.world.coordinator.algorithm1``: ``algorithm1_mode`` follows Algorithm 1, lines
  8-16 — below NA_desired with alignment on, lifters "align" and no jamming; at or above
  NA_desired with jamming on, jam and lifters "vibrate" (on 12-subunit loops, where the
  switch is NA_desired itself; other sizes: ``tests/test_alignment_switch.py``);
  jamming stays latched once on even if NA drops; the rock option gives "rock".
  ``target_reached`` is line 7 (within 15 cm: 0.149 m stops, 0.151 m does not).
  ``active_driving_fraction`` is eq (12): 1 with all active, 0 with none, and equal for
  failure sets that differ only by side-on subunits (the paper's two-versus-four failed
  subunits). ``target_direction_rad`` points from the mean position to the target.
- ``agents.policy.target_direction_rad(centre, target)`` is α, pointing from the
  given centre of geometry to the target (all four quadrants, and at random).
- ``bcsr.agents.policy.tracking_decision``: pullers keep their tracking η of the heading
  relative to α (computed from the goal's target and the centre); lifters take the
  lifter behaviour (align → +1, rock → rocking_eta(t), vibrate → 0); ``decide``
  dispatches on the goal, a shape goal's subunit reading its own row, and under a
  tracking goal depends on the centre (moving the centre past the target flips a
  front puller to pushing) but not on the subunit's own position; ``decide_all``
  equals one ``decide`` per live subunit (0 for the others), in lifter-only loops too.
- Importing every ``agents`` module pulls in neither pymunk nor pettingzoo, and the
  agent-side modules (tracking, alignment, shape_control, policy, protocol, bus)
  import without numpy.
"""

import math
import pkgutil
import random
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import bcsr.agents
from bcsr.agents import paper
from bcsr.agents.alignment import (
    LIFTER_BEHAVIOURS,
    lifter_eta,
    normalised_alignment,
    rocking_eta,
)
from bcsr.agents.policy import (
    ShapeGoal,
    TrackingGoal,
    decide,
    decide_all,
    tracking_decision,
)
from bcsr.agents.policy import target_direction_rad as centre_to_target_rad
from bcsr.agents.shape_control import shape_eta
from bcsr.agents.tracking import TRACKING_COSTS, tracking_eta
from bcsr.world.coordinator.algorithm1 import (
    ModeDecision,
    TrackingOptions,
    active_driving_fraction,
    algorithm1_mode,
    centre_of_geometry,
    normalised_alignment_of,
    target_direction_rad,
    target_reached,
)

angle = st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False, allow_infinity=False)
headings_list = st.lists(angle, min_size=1, max_size=48)
prototype_loop = st.lists(angle, min_size=12, max_size=12)
"""The paper's N = 12, where Algorithm 1's switch is NA_desired itself."""
loop_headings = st.lists(angle, min_size=6, max_size=48)
"""Any loop the model builds (at least 6 subunits); the switch scales with its N."""
coordinate = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coordinate, coordinate)
time_s = st.floats(-1000.0, 1000.0, allow_nan=False, allow_infinity=False)


# --- normalised alignment, eq (7) -----------------------------------------------------


@given(xs=headings_list)
def test_normalised_alignment_is_mean_abs_cos(xs):
    na = normalised_alignment(xs)
    assert type(na) is float
    expected = sum(abs(math.cos(x)) for x in xs) / len(xs)
    assert na == pytest.approx(expected, abs=1e-12)
    assert 0.0 <= na <= 1.0
    # Any iterable of relative headings will do.
    assert normalised_alignment(tuple(xs)) == na
    assert normalised_alignment(x for x in xs) == na


@given(xs=headings_list, alpha=angle)
def test_normalised_alignment_of_uses_relative_heading(xs, alpha):
    expected = sum(abs(math.cos(x - alpha)) for x in xs) / len(xs)
    assert normalised_alignment_of(np.array(xs), alpha) == pytest.approx(
        expected, abs=1e-12
    )


@given(
    signs=st.lists(
        st.sampled_from((0.0, math.pi, -math.pi, 2 * math.pi)), min_size=1, max_size=30
    )
)
def test_normalised_alignment_all_aligned_is_one(signs):
    assert normalised_alignment(signs) == pytest.approx(1.0, abs=1e-12)


@given(
    sides=st.lists(
        st.sampled_from((math.pi / 2, -math.pi / 2, 3 * math.pi / 2)),
        min_size=1,
        max_size=30,
    )
)
def test_normalised_alignment_all_side_on_is_zero(sides):
    assert normalised_alignment(sides) == pytest.approx(0.0, abs=1e-12)


def test_normalised_alignment_single_subunit_and_example():
    assert normalised_alignment([0.0]) == 1.0
    assert normalised_alignment((math.pi,)) == 1.0
    assert normalised_alignment([math.pi / 2]) == pytest.approx(0.0, abs=1e-15)
    # Two aligned, two side-on: NA = 1/2.
    assert normalised_alignment([0.0, math.pi, math.pi / 2, -math.pi / 2]) == (
        pytest.approx(0.5)
    )
    # A circle of N subunits: NA = mean |cos| = 2/π for large N.
    ring = [2 * math.pi * k / 1200 for k in range(1200)]
    assert normalised_alignment(ring) == pytest.approx(2 / math.pi, abs=1e-5)


def test_normalised_alignment_raises_on_empty():
    with pytest.raises(ValueError):
        normalised_alignment([])
    with pytest.raises(ValueError):
        normalised_alignment(())
    with pytest.raises(ValueError):
        normalised_alignment(x for x in ())


# --- rocking and lifter behaviours ----------------------------------------------------


def test_rocking_frequency_is_paper_value():
    assert paper.ROCKING_FREQUENCY_HZ == 0.2


@settings(max_examples=200)
@given(t=time_s)
def test_rocking_half_periods(t):
    period = 1.0 / paper.ROCKING_FREQUENCY_HZ
    assert period == pytest.approx(5.0)
    phase = (t / period) - math.floor(t / period)
    assume(1e-9 < phase < 0.5 - 1e-9 or 0.5 + 1e-9 < phase < 1 - 1e-9)
    expected = 1 if phase < 0.5 else -1
    assert int(rocking_eta(t)) == expected


@settings(max_examples=200)
@given(t=st.floats(-500.0, 500.0, allow_nan=False), k=st.integers(-20, 20))
def test_rocking_period_is_five_seconds(t, k):
    phase = (t / 5.0) % 1.0
    assume(min(phase, abs(phase - 0.5), 1.0 - phase) > 1e-6)
    assert int(rocking_eta(t + 5.0 * k)) == int(rocking_eta(t))
    # Half a period later the direction has reversed.
    assert int(rocking_eta(t + 2.5)) == -int(rocking_eta(t))


def test_rocking_examples():
    expected = {
        0.0: 1,
        1.0: 1,
        2.4: 1,
        2.6: -1,
        4.9: -1,
        5.0: 1,
        7.4: 1,
        7.6: -1,
        -0.1: -1,
        -2.6: 1,
    }
    for t, eta in expected.items():
        assert rocking_eta(t) == eta, t
    # 20 s sampled every 10 ms, one call per sample.
    etas = [rocking_eta(0.01 * k) for k in range(2000)]
    assert all(type(eta) is int for eta in etas)
    assert set(etas) == {-1, 1}
    # Each 5 s period is half forward, half backward.
    for start in range(0, 2000, 500):
        window = etas[start : start + 500]
        assert window.count(1) == pytest.approx(250, abs=1)
        assert window[0] == 1 and window[-1] == -1


@given(t=time_s)
def test_lifter_eta_behaviours(t):
    assert lifter_eta("vibrate", t) == 0
    assert lifter_eta("align", t) == 1
    assert lifter_eta("rock", t) == rocking_eta(t)
    for behaviour in LIFTER_BEHAVIOURS:
        assert type(lifter_eta(behaviour, t)) is int
    assert type(rocking_eta(t)) is int


@given(
    ts=st.lists(time_s, min_size=1, max_size=20),
    behaviour=st.sampled_from(LIFTER_BEHAVIOURS),
    data=st.data(),
)
def test_decide_all_lifters_follow_lifter_eta(ts, behaviour, data):
    # A loop of side-on subunits (all lifters): every live one answers lifter_eta,
    # the same as it would alone, at every time.
    centre = data.draw(point)
    target = data.draw(point)
    alpha = centre_to_target_rad(centre, target)
    n = data.draw(st.integers(1, 24))
    headings = [alpha + (math.pi / 2 if k % 2 else -math.pi / 2) for k in range(n)]
    positions = [(0.1 * k, 0.0) for k in range(n)]
    live = data.draw(st.lists(st.booleans(), min_size=n, max_size=n))
    goal = TrackingGoal(target_m=target, lifters=behaviour)
    for t in ts:
        etas = decide_all(positions, headings, live, t, goal, centre)
        assert etas == [
            decide(i, positions[i], headings[i], t, goal, centre) if live[i] else 0
            for i in range(n)
        ]
        assert etas == [lifter_eta(behaviour, t) if alive else 0 for alive in live]


def test_lifter_eta_unknown_raises():
    with pytest.raises(ValueError):
        lifter_eta("dance", 0.0)


# --- Algorithm 1 ----------------------------------------------------------------------


def headings_with_alignment(count, fraction_aligned, alpha=0.0):
    """Headings where a fraction of the subunits face ±t̂ and the rest are side-on."""
    aligned = round(count * fraction_aligned)
    return np.array(
        [alpha + (0.0 if i % 2 else math.pi) for i in range(aligned)]
        + [alpha + math.pi / 2] * (count - aligned)
    )


@given(xs=prototype_loop, alpha=angle, margin=st.floats(1e-6, 0.5))
def test_algorithm1_below_desired_with_align(xs, alpha, margin):
    na = normalised_alignment_of(np.array(xs), alpha)
    # NA_desired just above the loop's NA (drawn from it, not filtered for it).
    desired = na + margin
    assume(desired <= 1.0)
    for jam_option in (False, True):
        options = TrackingOptions(align=True, jam=jam_option, na_desired=desired)
        mode = algorithm1_mode(xs, alpha, options, jammed_already=False)
        assert isinstance(mode, ModeDecision)
        assert mode.normalised_alignment == pytest.approx(na, abs=1e-12)
        assert mode.lifters == "align"
        assert mode.jam is False


@given(xs=prototype_loop, alpha=angle, margin=st.floats(0.0, 0.5), align=st.booleans())
def test_algorithm1_at_or_above_desired_with_jam(xs, alpha, margin, align):
    na = normalised_alignment_of(np.array(xs), alpha)
    # NA_desired at or just below the loop's NA (drawn from it, not filtered for it).
    desired = na - margin
    assume(desired > 0.0)
    options = TrackingOptions(align=align, jam=True, na_desired=desired)
    mode = algorithm1_mode(xs, alpha, options, jammed_already=False)
    assert mode.jam is True
    assert mode.lifters == "vibrate"


@given(xs=prototype_loop, alpha=angle)
def test_algorithm1_exactly_at_desired_counts_as_aligned(xs, alpha):
    na = normalised_alignment_of(np.array(xs), alpha)
    options = TrackingOptions(align=True, jam=True, na_desired=na)
    mode = algorithm1_mode(xs, alpha, options, jammed_already=False)
    assert mode.jam is True
    assert mode.lifters == "vibrate"


@given(xs=prototype_loop, alpha=angle, margin=st.floats(0.0, 0.5), align=st.booleans())
def test_algorithm1_above_desired_without_jam(xs, alpha, margin, align):
    na = normalised_alignment_of(np.array(xs), alpha)
    desired = na - margin  # at or below the loop's NA, drawn rather than filtered
    assume(desired > 0.0)
    options = TrackingOptions(align=align, jam=False, na_desired=desired)
    mode = algorithm1_mode(xs, alpha, options, jammed_already=False)
    assert mode.jam is False
    assert mode.lifters == "vibrate"


@given(xs=prototype_loop, alpha=angle, margin=st.floats(1e-6, 0.5))
def test_algorithm1_below_desired_without_align_vibrates(xs, alpha, margin):
    na = normalised_alignment_of(np.array(xs), alpha)
    desired = na + margin  # above the loop's NA, drawn rather than filtered
    assume(desired <= 1.0)
    options = TrackingOptions(align=False, jam=True, na_desired=desired)
    mode = algorithm1_mode(xs, alpha, options, jammed_already=False)
    assert mode.lifters == "vibrate"
    assert mode.jam is False


def test_algorithm1_jam_latches():
    options = TrackingOptions(align=True, jam=True, na_desired=0.8)
    aligned = headings_with_alignment(12, 1.0)
    side_on = headings_with_alignment(12, 0.25)
    assert normalised_alignment_of(aligned, 0.0) >= 0.8
    assert normalised_alignment_of(side_on, 0.0) < 0.8
    first = algorithm1_mode(side_on, 0.0, options, jammed_already=False)
    assert (first.lifters, first.jam) == ("align", False)
    second = algorithm1_mode(aligned, 0.0, options, jammed_already=first.jam)
    assert (second.lifters, second.jam) == ("vibrate", True)
    # NA drops again under the jammed shape: jamming stays on, lifters keep vibrating.
    third = algorithm1_mode(side_on, 0.0, options, jammed_already=second.jam)
    assert third.jam is True
    assert third.lifters == "vibrate"
    assert third.normalised_alignment < 0.8


def test_the_tracking_task_keeps_the_jam_latched_tick_after_tick():
    from bcsr.world.coordinator.tasks import TrackingTask
    from bcsr.world.physics.simulation import WorldState

    def state(headings, time_s):
        count = len(headings)
        angles = np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
        return WorldState(
            time_s=time_s,
            positions_m=0.3 * np.column_stack([np.cos(angles), np.sin(angles)]),
            headings_rad=np.asarray(headings, float),
            failed=np.zeros(count, dtype=bool),
            jam_level=0.0,
        )

    options = TrackingOptions(align=True, jam=True, na_desired=0.8)
    task = TrackingTask((5.0, 0.0), options)
    side_on = headings_with_alignment(12, 0.25)
    aligned = headings_with_alignment(12, 1.0)
    task.start(state(side_on, 0.0))
    goals = [
        task.update(state(h, 0.1 * k)).goal
        for k, h in enumerate(
            [side_on, side_on, aligned, side_on, side_on, aligned, side_on]
        )
    ]
    assert [g.jam for g in goals] == [False, False, True, True, True, True, True]
    assert [g.lifters for g in goals] == ["align", "align"] + ["vibrate"] * 5
    # Without the jam option the same sequence never jams, and aligns while NA is low.
    plain = TrackingTask((5.0, 0.0), TrackingOptions(align=True, jam=False))
    plain.start(state(side_on, 0.0))
    goals = [
        plain.update(state(h, 0.1 * k)).goal
        for k, h in enumerate([side_on, aligned, side_on])
    ]
    assert [g.jam for g in goals] == [False, False, False]
    assert [g.lifters for g in goals] == ["align", "vibrate", "align"]


@given(
    xs=loop_headings,
    alpha=angle,
    options=st.builds(
        TrackingOptions,
        align=st.booleans(),
        jam=st.booleans(),
        na_desired=st.floats(0.05, 0.95),
    ),
)
def test_algorithm1_jam_latched_for_any_na(xs, alpha, options):
    assert algorithm1_mode(xs, alpha, options, jammed_already=True).jam is True


@given(
    xs=loop_headings,
    alpha=angle,
    align=st.booleans(),
    jam=st.booleans(),
    jammed=st.booleans(),
    desired=st.floats(0.05, 0.95),
)
def test_algorithm1_rock_option(xs, alpha, align, jam, jammed, desired):
    options = TrackingOptions(align=align, jam=jam, rock=True, na_desired=desired)
    assert algorithm1_mode(xs, alpha, options, jammed_already=jammed).lifters == "rock"


def test_algorithm1_default_desired_is_simulation_value():
    assert TrackingOptions().na_desired == 0.8
    assert paper.NORMALISED_ALIGNMENT_DESIRED_EXPERIMENT == 0.75


# --- stop condition, target direction and f_active ------------------------------------


@pytest.mark.parametrize(
    "distance, reached", [(0.149, True), (0.151, False), (0.0, True), (1.0, False)]
)
@pytest.mark.parametrize("direction", [0.0, 1.0, -2.5])
def test_target_reached_threshold(distance, reached, direction):
    target = np.array([1.2, -0.7])
    near = target + distance * np.array([math.cos(direction), math.sin(direction)])
    far = target + np.array([3.0, 3.0])
    positions = np.array([far, near, far + 1.0])
    assert target_reached(positions, target) is reached
    # A single subunit works too.
    assert target_reached(near, target) is reached


@given(positions=st.lists(point, min_size=1, max_size=20), target=point)
def test_target_reached_iff_some_subunit_within_15cm(positions, target):
    distances = [math.hypot(p[0] - target[0], p[1] - target[1]) for p in positions]
    assume(all(abs(d - 0.15) > 1e-9 for d in distances))
    expected = any(d < 0.15 for d in distances)
    assert target_reached(np.array(positions), target) == expected


@given(positions=st.lists(point, min_size=1, max_size=20), target=point)
def test_target_direction_points_from_mean_to_target(positions, target):
    centre = np.mean(np.array(positions), axis=0)
    assert np.allclose(centre_of_geometry(positions), centre, atol=1e-12)
    delta = np.asarray(target) - centre
    distance = float(np.hypot(*delta))
    assume(distance > 1e-6)
    alpha = target_direction_rad(positions, target)
    assert -math.pi <= alpha <= math.pi
    assert np.allclose(
        distance * np.array([math.cos(alpha), math.sin(alpha)]), delta, atol=1e-9
    )


def test_target_direction_examples():
    square = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
    assert target_direction_rad(square, (5.0, 0.0)) == pytest.approx(0.0)
    assert target_direction_rad(square, (0.0, 5.0)) == pytest.approx(math.pi / 2)
    assert target_direction_rad(square, (-5.0, -5.0)) == pytest.approx(-3 * math.pi / 4)
    # The mean, not a subunit: a target right of subunit 0 but left of the centre.
    assert abs(target_direction_rad([(0, 0), (10, 0)], (2.0, 0.0))) == (
        pytest.approx(math.pi)
    )


@given(xs=headings_list, alpha=angle)
def test_active_fraction_all_and_none(xs, alpha):
    weight = [abs(math.cos(x - alpha)) for x in xs]
    assume(sum(weight) > 1e-6)
    n = len(xs)
    assert active_driving_fraction(xs, alpha, np.ones(n, bool)) == pytest.approx(1.0)
    assert active_driving_fraction(xs, alpha, np.zeros(n, bool)) == 0.0


@given(xs=headings_list, alpha=angle, data=st.data())
def test_active_fraction_is_eq12(xs, alpha, data):
    weight = [abs(math.cos(x - alpha)) for x in xs]
    assume(sum(weight) > 1e-6)
    active = data.draw(st.lists(st.booleans(), min_size=len(xs), max_size=len(xs)))
    expected = sum(w for w, a in zip(weight, active, strict=True) if a) / sum(weight)
    f = active_driving_fraction(xs, alpha, active)
    assert f == pytest.approx(expected, abs=1e-12)
    assert 0.0 <= f <= 1.0 + 1e-12


@given(xs=st.lists(angle, min_size=2, max_size=24), alpha=angle, data=st.data())
def test_active_fraction_ignores_side_on_failures(xs, alpha, data):
    # Add side-on subunits; failing them as well changes nothing (cos x = 0).
    side = data.draw(st.integers(1, 4))
    headings = np.array(
        xs + [alpha + math.pi / 2 * (1 if k % 2 else -1) for k in range(side)]
    )
    n = len(xs)
    # A float side-on heading has |cos| ~ 1e-15, not 0: keep the total well above it.
    assume(sum(abs(math.cos(x - alpha)) for x in xs) > 0.1)
    failed = data.draw(st.lists(st.booleans(), min_size=n, max_size=n))
    active_few_failed = np.array([not f for f in failed] + [True] * side)
    active_more_failed = np.array([not f for f in failed] + [False] * side)
    assert active_driving_fraction(headings, alpha, active_few_failed) == pytest.approx(
        active_driving_fraction(headings, alpha, active_more_failed), abs=1e-12
    )


def test_active_fraction_of_no_subunits_is_zero_not_nan():
    assert active_driving_fraction([], 0.0, []) == 0.0


def test_active_fraction_two_versus_four_failed_circle():
    # The paper's Fig 13 argument: a 12-subunit circle moving along +x; two extra failed
    # subunits perpendicular to the motion leave f_active unchanged.
    headings = np.linspace(0, 2 * math.pi, 12, endpoint=False)  # outward on a circle
    alpha = 0.0
    two = np.ones(12, bool)
    two[[0, 1]] = False
    four = two.copy()
    four[[3, 9]] = False  # θ = 90° and 270°
    f_two = active_driving_fraction(headings, alpha, two)
    f_four = active_driving_fraction(headings, alpha, four)
    assert f_two < 1.0
    assert f_two == pytest.approx(f_four, abs=1e-12)
    # Failing an aligned subunit instead does lower it.
    other = two.copy()
    other[6] = False
    assert active_driving_fraction(headings, alpha, other) < f_two - 0.1


# --- the subunit's tracking decision --------------------------------------------------


@settings(max_examples=200)
@given(
    xs=headings_list,
    centre=point,
    target=point,
    t=time_s,
    lifters=st.sampled_from(LIFTER_BEHAVIOURS),
    cost=st.sampled_from(TRACKING_COSTS),
    jam=st.booleans(),
)
def test_tracking_decision_pullers_and_lifters(
    xs, centre, target, t, lifters, cost, jam
):
    alpha = centre_to_target_rad(centre, target)
    goal = TrackingGoal(target_m=target, lifters=lifters, jam=jam, cost=cost)
    lifter_value = {"vibrate": 0, "align": 1, "rock": rocking_eta(t)}[lifters]
    etas = []
    for x in xs:
        eta = tracking_decision(x, t, goal, centre)
        assert type(eta) is int
        tracking = tracking_eta(x - alpha, cost)
        if tracking != 0:
            assert eta == tracking  # pullers keep pulling or pushing
        else:
            assert eta == lifter_value  # lifters follow the broadcast behaviour
        etas.append(eta)
    # decide() dispatches a tracking goal to the same law, whatever the subunit's own
    # position: only the centre of geometry enters α.
    positions = [(0.0, 0.0)] * len(xs)
    for i, x in enumerate(xs):
        assert decide(i, positions[i], x, t, goal, centre) == etas[i]
        assert decide(i, (3.0, -1.0), x, t, goal, centre) == etas[i]
    # One subunit alone decides the same as within the loop.
    assert decide_all(positions, xs, [True] * len(xs), t, goal, centre) == etas


def test_tracking_decision_examples():
    # The target lies 2 m from the centre in direction 0.3 rad.
    centre = (1.0, -2.0)
    target = (centre[0] + 2.0 * math.cos(0.3), centre[1] + 2.0 * math.sin(0.3))
    alpha = centre_to_target_rad(centre, target)
    assert alpha == pytest.approx(0.3, abs=1e-12)
    # Relative headings: 0 (front puller), π (rear pusher), π/2 (lifter).
    headings = [x + alpha for x in (0.0, math.pi, math.pi / 2)]
    for lifters, t, expected in [
        ("vibrate", 0.0, [1, -1, 0]),
        ("align", 0.0, [1, -1, 1]),
        ("rock", 1.0, [1, -1, 1]),
        ("rock", 3.0, [1, -1, -1]),
    ]:
        goal = TrackingGoal(target_m=target, lifters=lifters)
        assert [tracking_decision(x, t, goal, centre) for x in headings] == (
            expected
        ), lifters
        positions = [(0.0, 0.0)] * 3
        assert decide_all(positions, headings, [True] * 3, t, goal, centre) == expected
        # The lifter dropped out of the loop answers 0, the others are unchanged.
        assert decide_all(
            positions, headings, [True, True, False], t, goal, centre
        ) == (expected[:2] + [0])


def test_policy_target_direction_points_from_centre_and_decide_uses_centre():
    # α points from the centre of geometry to the target, in all four quadrants, from
    # a centre away from the origin (so the centre really is subtracted).
    centre = (2.0, -1.0)
    for (dx, dy), expected in [
        ((3.0, 3.0), math.pi / 4),  # first quadrant
        ((-3.0, 3.0), 3 * math.pi / 4),  # second
        ((-3.0, -3.0), -3 * math.pi / 4),  # third
        ((3.0, -3.0), -math.pi / 4),  # fourth
        ((1.0, 0.0), 0.0),
        ((0.0, 2.0), math.pi / 2),
        ((0.0, -2.0), -math.pi / 2),
    ]:
        target = (centre[0] + dx, centre[1] + dy)
        alpha = centre_to_target_rad(centre, target)
        assert type(alpha) is float
        assert alpha == pytest.approx(expected, abs=1e-12), (dx, dy)
        assert alpha == math.atan2(dy, dx)
        # Swapping centre and target reverses the direction.
        back = centre_to_target_rad(target, centre)
        assert math.cos(back) == pytest.approx(-math.cos(alpha), abs=1e-12)
        assert math.sin(back) == pytest.approx(-math.sin(alpha), abs=1e-12)
    # From the origin it is the target's own polar angle.
    assert centre_to_target_rad((0.0, 0.0), (-1.0, -1.0)) == pytest.approx(
        -3 * math.pi / 4
    )

    # decide() under a tracking goal depends on the centre: a subunit heading +x is a
    # front puller (η = +1) while the centre is left of the target, and a rear pusher
    # (η = −1) once the centre moves to the other side of the target.
    target = (1.0, 0.5)
    goal = TrackingGoal(target_m=target, lifters="vibrate")
    position = (0.0, 0.5)  # the subunit's own position does not move
    left, right = (-1.0, 0.5), (3.0, 0.5)
    assert centre_to_target_rad(left, target) == 0.0
    assert abs(centre_to_target_rad(right, target)) == pytest.approx(math.pi)
    for t in (0.0, 1.0, 3.0):
        assert decide(0, position, 0.0, t, goal, left) == 1
        assert decide(0, position, 0.0, t, goal, right) == -1
        assert tracking_decision(0.0, t, goal, left) == 1
        assert tracking_decision(0.0, t, goal, right) == -1
        assert decide_all([position], [0.0], [True], t, goal, left) == [1]
        assert decide_all([position], [0.0], [True], t, goal, right) == [-1]
    # The default centre is the origin: left of a target at +x, right of one at −x.
    assert decide(0, position, 0.0, 0.0, TrackingGoal(target_m=(2.0, 0.0))) == 1
    assert decide(0, position, 0.0, 0.0, TrackingGoal(target_m=(-2.0, 0.0))) == -1


@given(centre=point, target=point)
def test_policy_target_direction_is_centre_to_target(centre, target):
    delta = (target[0] - centre[0], target[1] - centre[1])
    distance = math.hypot(*delta)
    assume(distance > 1e-6)
    alpha = centre_to_target_rad(centre, target)
    assert -math.pi <= alpha <= math.pi
    assert distance * math.cos(alpha) == pytest.approx(delta[0], abs=1e-9)
    assert distance * math.sin(alpha) == pytest.approx(delta[1], abs=1e-9)
    # agents.algorithm1's version is the same α from the mean of the positions.
    # The same direction (±π are one direction: signed zeros may pick either).
    other = target_direction_rad([centre], target)
    assert math.cos(other - alpha) == pytest.approx(1.0, abs=1e-12)


@given(
    data=st.lists(st.tuples(point, angle, point), min_size=1, max_size=20),
    t=time_s,
    seed=st.integers(0, 2**32 - 1),
)
def test_decide_shape_goal_reads_own_row(data, t, seed):
    positions = [d[0] for d in data]
    headings = [d[1] for d in data]
    desired = [d[2] for d in data]
    goal = ShapeGoal(desired_positions_m=desired)
    expected = [shape_eta(p, h, d) for p, h, d in data]
    assert [
        decide(i, positions[i], headings[i], t, goal) for i in range(len(data))
    ] == (expected)
    assert decide_all(positions, headings, [True] * len(data), t, goal) == expected
    # A subset of subunits, asked in any order, each reads its own row.
    order = list(range(len(data)))
    random.Random(seed).shuffle(order)
    subset = order[: max(1, len(order) // 2)]
    for i in subset:
        assert decide(i, positions[i], headings[i], t, goal) == expected[i]
    live = [i in subset for i in range(len(data))]
    assert decide_all(positions, headings, live, t, goal) == [
        e if alive else 0 for e, alive in zip(expected, live, strict=True)
    ]
    # The coordinator may hand over its numpy rows: the subunit reads them the same.
    array_goal = ShapeGoal(desired_positions_m=np.array(desired))
    for i in order:
        assert decide(i, positions[i], headings[i], t, array_goal) == expected[i]


# --- agents stays free of the physics, and the agent side of numpy -------------------

AGENT_MODULES = (
    "bcsr.agents.access",
    "bcsr.agents.agent_process",
    "bcsr.agents.alignment",
    "bcsr.agents.bus",
    "bcsr.agents.paper",
    "bcsr.agents.policy",
    "bcsr.agents.protocol",
    "bcsr.agents.shape_control",
    "bcsr.agents.stopping",
    "bcsr.agents.tracking",
    "bcsr.agents.wire",
)
"""What a subunit runs, and all that ``agents/`` holds: none of it may pull in numpy
(14 MB a process), pymunk or pettingzoo."""


def run_python(code):
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60
    )


def test_agents_import_neither_pymunk_nor_pettingzoo_nor_numpy():
    modules = sorted(
        f"bcsr.agents.{m.name}" for m in pkgutil.iter_modules(bcsr.agents.__path__)
    )
    assert modules == sorted(AGENT_MODULES)
    code = (
        "import importlib, sys\n"
        "assert 'numpy' not in sys.modules, 'numpy preloaded'\n"
        f"for name in {list(AGENT_MODULES)!r}:\n"
        "    importlib.import_module(name)\n"
        "heavy = sorted(m for m in sys.modules\n"
        "               if m.split('.')[0] in ('numpy', 'pymunk', 'pettingzoo'))\n"
        "assert not heavy, heavy\n"
    )
    result = run_python(code)
    assert result.returncode == 0, result.stderr
    # The check can fail: the same subprocess does see numpy once a coordinator-side
    # module (bcsr.world.coordinator.shapes) is imported.
    probe = run_python(
        "import sys, bcsr.agents.policy; assert 'numpy' not in sys.modules\n"
        "import bcsr.world.coordinator.shapes; assert 'numpy' in sys.modules"
    )
    assert probe.returncode == 0, probe.stderr

"""Target tracking, eqs (3)-(6): the closed-form roles of ``bcsr.agents.tracking``.

What is checked:

- ``tracking_eta(x, "exact")`` is a true minimiser of ``subunit_cost_exact`` (eq 3/4)
  over η ∈ {-1, 0, 1}, found by brute force, for random headings and random f_w > f_k.
- ``tracking_eta(x, "linearised")``: |η| minimises ``subunit_cost_linearised`` (eq 5)
  over {0, 1} by brute force, and a puller's sign satisfies η·cos x ≥ 0 (§III-A-2).
- The closed form matches the paper's stated threshold, puller iff
  cos(2x) ≥ −f_k/f_w, including the paper's own numbers (f_w = 1.6 N, f_k = 0.76 N):
  x = 0 pulls forward, x = π pushes backward, x = π/2 lifts.
- The cost functions themselves are eq (3) and eq (5) written out by hand.
- The API is scalar plain Python: ``tracking_eta`` returns an ``int``, ``is_puller`` a
  ``bool`` and the costs a ``float`` (no numpy types; that the agent-side modules
  import without numpy is checked in ``test_alignment_law``).
- ``bcsr.agents.policy.decide_all`` under a tracking goal equals one ``decide`` call per
  subunit (0 for the subunits not live), and a live subunit's η is its tracking η, or
  its lifter behaviour's η if it is a lifter, for random headings, targets, centres of
  geometry (α = ``target_direction_rad(centre, target)``), costs, lifter behaviours
  and live sets; mismatched lengths are refused.
"""

import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from bcsr.agents import paper
from bcsr.agents.alignment import LIFTER_BEHAVIOURS, lifter_eta
from bcsr.agents.policy import TrackingGoal, decide, decide_all, target_direction_rad
from bcsr.agents.tracking import (
    TRACKING_COSTS,
    is_puller,
    puller_direction,
    subunit_cost_exact,
    subunit_cost_linearised,
    tracking_eta,
)

FW = paper.WHEG_TRACTION_N
FK = paper.VIBRATING_FRICTION_N
ETAS = (-1, 0, 1)

headings = st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False, allow_infinity=False)
traction = st.floats(0.05, 20.0, allow_nan=False, allow_infinity=False)
friction_ratio = st.floats(0.01, 0.99, allow_nan=False, allow_infinity=False)


def test_paper_constants():
    assert FW == 1.6
    assert FK == 0.76


# --- the cost functions are the paper's equations -------------------------------------


@given(x=headings, eta=st.sampled_from(ETAS), fw=traction, ratio=friction_ratio)
def test_exact_cost_is_eq3(x, eta, fw, ratio):
    fk = ratio * fw
    # f_i = η f_w (cos x t̂ + sin x n̂), f_k,i = (1 − |η|) f_k t̂,
    # J = |f·n̂| − f·t̂ + f_k·t̂.
    f_t, f_n = eta * fw * math.cos(x), eta * fw * math.sin(x)
    expected = abs(f_n) - f_t + (1 - abs(eta)) * fk
    cost = subunit_cost_exact(eta, x, fw, fk)
    assert cost == pytest.approx(expected, abs=1e-12)


@given(x=headings, eta=st.sampled_from(ETAS), fw=traction, ratio=friction_ratio)
def test_linearised_cost_is_eq5(x, eta, fw, ratio):
    fk = ratio * fw
    expected = -abs(eta) * fw * math.cos(2 * x) + (1 - abs(eta)) * fk
    assert subunit_cost_linearised(eta, x, fw, fk) == pytest.approx(expected, abs=1e-12)


@given(x=headings)
def test_linearised_cost_depends_on_magnitude_only(x):
    assert subunit_cost_linearised(1, x) == subunit_cost_linearised(-1, x)


@given(x=headings)
def test_exact_cost_with_sign_convention_is_eq4(x):
    # With η cos x ≥ 0 (the paper's presumption), eq (3) becomes eq (4):
    # |η f_w sin x| − |η f_w cos x| + (1 − |η|) f_k.
    eta = 1 if math.cos(x) >= 0 else -1
    eq4 = abs(FW * math.sin(x)) - abs(FW * math.cos(x))
    assert subunit_cost_exact(eta, x) == pytest.approx(eq4, abs=1e-12)


# --- brute-force optimality -----------------------------------------------------------


@given(x=headings)
def test_exact_eta_is_brute_force_minimiser_paper_numbers(x):
    eta = tracking_eta(x, "exact")
    assert eta in ETAS
    costs = [subunit_cost_exact(e, x) for e in ETAS]
    assert subunit_cost_exact(eta, x) <= min(costs) + 1e-12


@settings(max_examples=200)
@given(x=headings, fw=traction, ratio=friction_ratio)
def test_exact_eta_is_brute_force_minimiser(x, fw, ratio):
    fk = ratio * fw
    eta = tracking_eta(x, "exact", fw, fk)
    assert eta in ETAS
    costs = [subunit_cost_exact(e, x, fw, fk) for e in ETAS]
    assert subunit_cost_exact(eta, x, fw, fk) <= min(costs) + 1e-12


@settings(max_examples=200)
@given(x=headings, fw=traction, ratio=friction_ratio)
def test_linearised_magnitude_is_brute_force_minimiser(x, fw, ratio):
    fk = ratio * fw
    eta = tracking_eta(x, "linearised", fw, fk)
    assert eta in ETAS
    costs = {m: subunit_cost_linearised(m, x, fw, fk) for m in (0, 1)}
    assert costs[abs(eta)] <= min(costs.values()) + 1e-12
    if abs(eta) == 1:
        assert eta * math.cos(x) >= 0.0


@given(x=headings, fw=traction, ratio=friction_ratio)
def test_exact_puller_sign_satisfies_eta_cos_nonnegative(x, fw, ratio):
    eta = tracking_eta(x, "exact", fw, ratio * fw)
    if eta != 0:
        assert eta * math.cos(x) >= 0.0


@given(x=headings, fw=traction, ratio=friction_ratio)
def test_exact_and_linearised_share_the_sign_rule(x, fw, ratio):
    # Where both costs make the subunit a puller (or both a lifter), the η is the same:
    # the two laws differ only in the role threshold, not in the puller's sign.
    fk = ratio * fw
    threshold = -fk / fw
    lin = math.cos(2 * x) - threshold
    exa = abs(math.cos(x)) - abs(math.sin(x)) - threshold
    assume(abs(lin) > 1e-9 and abs(exa) > 1e-9)
    assume((lin > 0) == (exa > 0))
    exact = tracking_eta(x, "exact", fw, fk)
    assert exact == tracking_eta(x, "linearised", fw, fk)


# --- the paper's closed-form threshold ------------------------------------------------


@settings(max_examples=200)
@given(x=headings, fw=traction, ratio=friction_ratio)
def test_linearised_threshold_cos2x(x, fw, ratio):
    fk = ratio * fw
    c2 = math.cos(2 * x)
    assume(abs(c2 + fk / fw) > 1e-12)  # avoid rounding right at the threshold
    expected_puller = c2 >= -fk / fw
    eta = tracking_eta(x, "linearised", fw, fk)
    assert (eta != 0) == expected_puller
    assert is_puller(x, "linearised", fw, fk) == expected_puller
    if expected_puller:
        assert eta == (1 if math.cos(x) >= 0 else -1)


@pytest.mark.parametrize("cost", TRACKING_COSTS)
@pytest.mark.parametrize(
    "x, expected",
    [
        (0.0, 1),
        (math.pi, -1),
        (-math.pi, -1),
        (2 * math.pi, 1),
        (math.pi / 2, 0),
        (-math.pi / 2, 0),
        (3 * math.pi / 2, 0),
        (math.pi / 4, 1),  # cos 2x = 0 ≥ −0.475
        (3 * math.pi / 4, -1),
    ],
)
def test_paper_numbers_examples(cost, x, expected):
    assert tracking_eta(x, cost) == expected


def test_paper_threshold_angle_linearised():
    # cos(2x) = −f_k/f_w at x* = ½ arccos(−0.475) ≈ 59.2°.
    x_star = 0.5 * math.acos(-FK / FW)
    assert math.degrees(x_star) == pytest.approx(59.18, abs=0.01)
    assert tracking_eta(x_star - 1e-6) == 1
    assert tracking_eta(x_star + 1e-6) == 0
    assert tracking_eta(math.pi - x_star + 1e-6) == -1
    assert tracking_eta(math.pi - x_star - 1e-6) == 0


def test_paper_threshold_angle_exact():
    # |cos x| − |sin x| = −f_k/f_w, i.e. √2 cos(x + π/4) = −0.475 on (0, π/2).
    x_star = math.acos(-FK / FW / math.sqrt(2.0)) - math.pi / 4
    assert tracking_eta(x_star - 1e-6, "exact") == 1
    assert tracking_eta(x_star + 1e-6, "exact") == 0


def test_side_on_puller_direction_is_forward():
    assert puller_direction(math.pi / 2) in (1, -1)
    assert puller_direction(0.0) == 1
    assert puller_direction(math.pi) == -1


def test_unknown_cost_raises():
    with pytest.raises(ValueError):
        tracking_eta(0.0, "quadratic")


# --- scalar API and the whole loop ----------------------------------------------------


@given(x=headings, eta=st.sampled_from(ETAS), fw=traction, ratio=friction_ratio)
def test_scalar_api_returns_plain_python_types(x, eta, fw, ratio):
    fk = ratio * fw
    for cost in TRACKING_COSTS:
        role = tracking_eta(x, cost, fw, fk)
        assert type(role) is int and role in ETAS
        assert type(is_puller(x, cost, fw, fk)) is bool
    assert type(puller_direction(x)) is int
    assert type(subunit_cost_exact(eta, x, fw, fk)) is float
    assert type(subunit_cost_linearised(eta, x, fw, fk)) is float


coordinate = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)


@given(
    data=st.lists(
        st.tuples(st.tuples(coordinate, coordinate), headings, st.booleans()),
        min_size=1,
        max_size=40,
    ),
    centre=st.tuples(coordinate, coordinate),
    target=st.tuples(coordinate, coordinate),
    cost=st.sampled_from(TRACKING_COSTS),
    lifters=st.sampled_from(LIFTER_BEHAVIOURS),
    jam=st.booleans(),
    t=st.floats(-1000.0, 1000.0, allow_nan=False, allow_infinity=False),
)
def test_decide_all_matches_per_subunit_decide(
    data, centre, target, cost, lifters, jam, t
):
    positions = [d[0] for d in data]
    xs = [d[1] for d in data]
    live = [d[2] for d in data]
    alpha = target_direction_rad(centre, target)
    goal = TrackingGoal(target_m=target, lifters=lifters, jam=jam, cost=cost)
    etas = decide_all(positions, xs, live, t, goal, centre)
    assert isinstance(etas, list)
    assert len(etas) == len(data)
    for i, (position, x, alive) in enumerate(data):
        assert type(etas[i]) is int
        if not alive:
            assert etas[i] == 0
            continue
        single = decide(i, position, x, t, goal, centre)
        assert type(single) is int
        assert etas[i] == single
        # Pullers keep their tracking η; lifters follow the broadcast behaviour.
        role = tracking_eta(x - alpha, cost)
        assert single == (role if role != 0 else lifter_eta(lifters, t))
    # Every subunit live: each answers as it would alone.
    everyone = decide_all(positions, xs, [True] * len(xs), t, goal, centre)
    alone = [decide(i, positions[i], xs[i], t, goal, centre) for i in range(len(xs))]
    assert everyone == alone


def test_decide_all_rejects_mismatched_lengths():
    goal = TrackingGoal(target_m=(1.0, 0.0))
    with pytest.raises(ValueError):
        decide_all([(0.0, 0.0)] * 3, [0.0, 1.0], [True] * 3, 0.0, goal)
    with pytest.raises(ValueError):
        decide_all([(0.0, 0.0)] * 2, [0.0, 1.0], [True] * 3, 0.0, goal)

"""Shape formation, eqs (8)-(11), and the desired shapes of Fig 9.

What is checked, for ``bcsr.agents.shape_control``:

- ``shape_cost`` is eq (8)/(9) written out: ||X_d − (X + η·4 cm·(cos θ, sin θ))||², and
  its expansion eq (10).
- ``shape_eta`` equals the brute-force argmin of ``shape_cost`` over η ∈ {-1, 0, 1} for
  random positions, headings and desired positions (exact ties assumed away).
- The 2 cm deadband of eq (11): a projection of 1.9 cm gives 0, 2.1 cm gives its sign,
  whatever the error across the heading.
- The API is scalar plain Python: ``shape_eta`` returns an ``int``, ``shape_cost`` and
  ``heading_projection_m`` a ``float``, for plain (x, y) tuples.
- ``bcsr.agents.policy.decide_all`` under a shape goal equals one ``decide`` call per
  subunit, each reading its own row of the desired positions (0 for the subunits not
  live), and that is ``shape_eta`` against the subunit's row.

And for ``bcsr.world.coordinator.shapes``, for every shape in ``SHAPE_NAMES`` and
N ∈ {6, 12, 24, 48, 96}:

- ``outline`` has the requested perimeter (0.5 %), is counter-clockwise (positive signed
  area) and is centred (area centroid at the origin within 1e-9 m);
- ``shape_positions`` returns N points on the outline, equally spaced by arc length
  (measured by projecting each point onto the dense outline), in counter-clockwise
  order, with chords no longer than the spacing; for the circle and the triangle all
  chords are equal and the angle around the centre increases monotonically;
- ``nearest_rotation`` is the brute-force argmin over the N cyclic shifts, recovers a
  known shift of noisy positions, and ``assign`` + ``shape_rms_error_m`` give 0 on the
  exact positions;
- ``center_m`` and ``orientation_rad`` translate and rotate (counter-clockwise) the
  points;
- ``fit_shape`` returns a rigid placement (cyclic shift + turn about the centre) of the
  shape's positions, recovers an exactly placed shape, and is no worse than a
  brute-force search over every shift and a fine grid of turns.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from bcsr.agents import paper
from bcsr.agents.policy import ShapeGoal, decide, decide_all
from bcsr.agents.shape_control import (
    STEP_LENGTH_M,
    heading_projection_m,
    shape_cost,
    shape_eta,
)
from bcsr.world.coordinator.shapes import (
    SHAPE_NAMES,
    assign,
    fit_shape,
    nearest_rotation,
    outline,
    shape_positions,
    shape_rms_error_m,
)

ETAS = (-1, 0, 1)
SPACING = paper.SUBUNIT_SPACING_M
COUNTS = (6, 12, 24, 48, 96)

coordinate = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coordinate, coordinate)
angle = st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False, allow_infinity=False)


# --- shape-formation law, eqs (8)-(11) ------------------------------------------------


def test_step_length_is_four_centimetres():
    assert STEP_LENGTH_M == pytest.approx(0.04)
    assert paper.SHAPE_DEADBAND_M == pytest.approx(0.02)


@given(position=point, heading=angle, desired=point, eta=st.sampled_from(ETAS))
def test_shape_cost_is_eq8_and_eq10(position, heading, desired, eta):
    s = STEP_LENGTH_M
    after = (
        position[0] + eta * s * math.cos(heading),
        position[1] + eta * s * math.sin(heading),
    )
    eq8 = (desired[0] - after[0]) ** 2 + (desired[1] - after[1]) ** 2
    cost = shape_cost(eta, position, heading, desired)
    assert cost == pytest.approx(eq8, abs=1e-12)
    # eq (10): (η s)² + |d|² − 2 η s |d| cos(∠d − θ), with c = |d| cos(∠d − θ).
    dx, dy = desired[0] - position[0], desired[1] - position[1]
    c = math.hypot(dx, dy) * math.cos(math.atan2(dy, dx) - heading)
    eq10 = (eta * s) ** 2 + dx * dx + dy * dy - 2 * eta * s * c
    assert cost == pytest.approx(eq10, abs=1e-12)
    assert heading_projection_m(position, heading, desired) == pytest.approx(
        c, abs=1e-12
    )


@settings(max_examples=200)
@given(position=point, heading=angle, desired=point)
def test_shape_eta_is_brute_force_argmin(position, heading, desired):
    costs = {e: shape_cost(e, position, heading, desired) for e in ETAS}
    best = min(costs.values())
    # Assume away exact ties between η = 0 and η = ±1 (|c| = 2 cm).
    assume(abs(costs[0] - min(costs[1], costs[-1])) > 1e-12)
    eta = shape_eta(position, heading, desired)
    assert eta in ETAS
    assert costs[eta] <= best + 1e-12
    assert costs[eta] == best


def offset(position, heading, along, across):
    """The point ``along`` metres ahead of ``position`` and ``across`` to its left."""
    c, s = math.cos(heading), math.sin(heading)
    return (position[0] + along * c - across * s, position[1] + along * s + across * c)


@settings(max_examples=200)
@given(
    heading=angle,
    along=st.floats(-0.1, 0.1, allow_nan=False),
    across=st.floats(-0.1, 0.1, allow_nan=False),
    position=point,
)
def test_shape_eta_near_deadband_is_argmin(heading, along, across, position):
    # Concentrate examples near the 2 cm threshold, where the decision is delicate.
    desired = offset(position, heading, along, across)
    costs = {e: shape_cost(e, position, heading, desired) for e in ETAS}
    tie = abs(costs[0] - min(costs[1], costs[-1])) <= 1e-12
    eta = shape_eta(position, heading, desired)
    if tie:
        assert eta == 0 or costs[eta] <= min(costs.values()) + 1e-12
    else:
        assert costs[eta] == min(costs.values())


@pytest.mark.parametrize("heading", [0.0, 0.3, math.pi / 2, 2.5, -2.0, math.pi])
@pytest.mark.parametrize("across", [0.0, 0.05, -0.3])
def test_deadband_two_centimetres(heading, across):
    position = (0.7, -0.4)
    for along, expected in [
        (0.019, 0),
        (-0.019, 0),
        (0.021, 1),
        (-0.021, -1),
        (0.0, 0),
        (0.5, 1),
        (-0.5, -1),
    ]:
        desired = offset(position, heading, along, across)
        assert shape_eta(position, heading, desired) == expected, (along, across)


def test_zero_error_gives_zero():
    assert shape_eta((1.0, 2.0), 0.7, (1.0, 2.0)) == 0


@given(position=point, heading=angle, desired=point, eta=st.sampled_from(ETAS))
def test_scalar_api_returns_plain_python_types(position, heading, desired, eta):
    result = shape_eta(position, heading, desired)
    assert type(result) is int and result in ETAS
    assert type(shape_cost(eta, position, heading, desired)) is float
    assert type(heading_projection_m(position, heading, desired)) is float
    # Rows given as lists read the same as tuples.
    assert shape_eta(list(position), heading, list(desired)) == result


@given(
    data=st.lists(
        st.tuples(point, angle, point, st.booleans()), min_size=1, max_size=30
    ),
    t=st.floats(-1000.0, 1000.0, allow_nan=False, allow_infinity=False),
    jam=st.booleans(),
)
def test_decide_all_matches_per_subunit_decide(data, t, jam):
    positions = [d[0] for d in data]
    headings = [d[1] for d in data]
    desired = [d[2] for d in data]
    live = [d[3] for d in data]
    goal = ShapeGoal(desired_positions_m=desired, jam=jam)
    etas = decide_all(positions, headings, live, t, goal)
    assert isinstance(etas, list)
    assert len(etas) == len(data)
    for i, (p, h, d, alive) in enumerate(data):
        assert type(etas[i]) is int
        if not alive:
            assert etas[i] == 0
            continue
        single = decide(i, p, h, t, goal)
        assert type(single) is int
        assert etas[i] == single
        # Subunit i reads row i of the broadcast, and the law is eq (11) against it.
        assert single == shape_eta(p, h, d)
    everyone = decide_all(positions, headings, [True] * len(data), t, goal)
    assert everyone == [shape_eta(p, h, d) for p, h, d, _ in data]
    # The coordinator's rows may come as a list of lists: same answers.
    rows = ShapeGoal(desired_positions_m=[list(d) for d in desired], jam=jam)
    assert decide_all(positions, headings, live, t, rows) == etas


# --- helpers for the shapes -----------------------------------------------------------


def signed_area(points):
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def area_centroid(points):
    x, y = points[:, 0], points[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    return np.array(
        [((x + xn) * cross).sum() / (6 * area), ((y + yn) * cross).sum() / (6 * area)]
    )


def polyline_perimeter(points):
    return float(np.sum(np.linalg.norm(np.roll(points, -1, axis=0) - points, axis=1)))


def arc_length_parameter(points, curve):
    """Arc-length position of each point along a closed polyline, and its distance."""
    a = curve
    b = np.roll(curve, -1, axis=0)
    seg = b - a
    seg_len = np.linalg.norm(seg, axis=1)
    start = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    rel = points[:, None, :] - a[None, :, :]  # (P, S, 2)
    t = np.clip(np.sum(rel * seg[None], axis=2) / seg_len**2, 0.0, 1.0)
    foot = a[None] + t[..., None] * seg[None]
    dist = np.linalg.norm(points[:, None, :] - foot, axis=2)
    nearest = np.argmin(dist, axis=1)
    rows = np.arange(len(points))
    arc = start[nearest] + t[rows, nearest] * seg_len[nearest]
    return arc, dist[rows, nearest], float(seg_len.sum())


def buildable(name, count):
    """Whether the loop is long enough for the shape (the C needs ≥ 9 subunits)."""
    try:
        outline(name, count * SPACING)
    except ValueError:
        return False
    return True


CASES = [(name, count) for name in SHAPE_NAMES for count in COUNTS]


# --- outlines -------------------------------------------------------------------------


@pytest.mark.parametrize("name, count", CASES)
def test_outline_perimeter_orientation_centre(name, count):
    perimeter = count * SPACING
    if not buildable(name, count):
        # Only a loop shorter than the prototype's may be too short for a band shape
        # (the C of a 6-subunit, 1.08 m loop); it must then say so, not draw nonsense.
        assert name in ("line", "c") and count < paper.SUBUNIT_COUNT_PROTOTYPE
        with pytest.raises(ValueError):
            shape_positions(name, count, SPACING)
        return
    curve = outline(name, perimeter)
    assert curve.ndim == 2 and curve.shape[1] == 2 and len(curve) > 100
    assert polyline_perimeter(curve) == pytest.approx(perimeter, rel=0.005)
    assert signed_area(curve) > 0.0
    assert np.all(np.abs(area_centroid(curve)) < 1e-9)


@given(
    name=st.sampled_from(SHAPE_NAMES),
    perimeter=st.floats(2.0, 30.0, allow_nan=False),
)
@settings(max_examples=40, deadline=None)
def test_outline_perimeter_any_length(name, perimeter):
    curve = outline(name, perimeter)
    assert polyline_perimeter(curve) == pytest.approx(perimeter, rel=0.005)
    assert signed_area(curve) > 0.0
    assert np.all(np.abs(area_centroid(curve)) < 1e-9)


def test_outline_rejects_bad_input():
    with pytest.raises(ValueError):
        outline("circle", 0.0)
    with pytest.raises(ValueError):
        outline("hexagon", 2.0)
    with pytest.raises(ValueError):
        outline("line", 0.5)  # shorter than the two half circles alone
    with pytest.raises(ValueError):
        shape_positions("circle", 2, SPACING)


def test_circle_outline_radius():
    curve = outline("circle", 12 * SPACING)
    radius = 12 * SPACING / (2 * math.pi)
    assert np.allclose(np.linalg.norm(curve, axis=1), radius, atol=1e-12)


def test_triangle_outline_is_equilateral():
    perimeter = 12 * SPACING
    curve = outline("triangle", perimeter)
    # The corners are the points farthest from the centre, at the circumradius.
    radius = np.linalg.norm(curve, axis=1)
    circumradius = perimeter / 3 / math.sqrt(3)
    assert radius.max() == pytest.approx(circumradius, rel=1e-9)
    assert radius.min() == pytest.approx(circumradius / 2, rel=1e-3)  # inradius


# --- desired positions ----------------------------------------------------------------


@pytest.mark.parametrize("name, count", [c for c in CASES if buildable(*c)])
def test_positions_equally_spaced_ccw(name, count):
    points = shape_positions(name, count, SPACING)
    assert points.shape == (count, 2)
    curve = outline(name, count * SPACING)
    arc, distance, total = arc_length_parameter(points, curve)
    # Every point lies on the outline.
    assert np.all(distance < 1e-9)
    # Consecutive arc-length gaps, in counter-clockwise order, are all P / N.
    gaps = np.mod(np.roll(arc, -1) - arc, total)
    assert np.allclose(gaps, total / count, rtol=0.0, atol=1e-9)
    # Chords never exceed the spacing along the membrane.
    chords = np.linalg.norm(np.roll(points, -1, axis=0) - points, axis=1)
    assert np.all(chords <= SPACING + 1e-9)
    assert np.all(chords > 0.0)
    # The positions are centred on the shape's centre too: their polygon winds CCW.
    assert signed_area(points) > 0.0


@pytest.mark.parametrize("name", ["circle", "triangle"])
@pytest.mark.parametrize("count", COUNTS)
def test_circle_and_triangle_equal_chords_and_monotone_angle(name, count):
    points = shape_positions(name, count, SPACING)
    chords = np.linalg.norm(np.roll(points, -1, axis=0) - points, axis=1)
    assert chords.max() - chords.min() < 1e-6
    if name == "triangle":
        # N is a multiple of 3, so the corners are desired positions and every chord
        # lies along a side: chord = spacing exactly.
        assert np.allclose(chords, SPACING, atol=1e-9)
    else:
        assert np.allclose(
            chords,
            2 * (count * SPACING / (2 * math.pi)) * math.sin(math.pi / count),
            atol=1e-5,
        )
    angles = np.unwrap(np.arctan2(points[:, 1], points[:, 0]))
    steps = np.diff(angles)
    assert np.all(steps > 0.0)
    # One full turn in total (the closing step included).
    closing = np.mod(angles[0] - angles[-1], 2 * math.pi)
    assert steps.sum() + closing == pytest.approx(2 * math.pi)


@pytest.mark.parametrize("count", [24, 48, 96])
def test_line_angle_monotone(count):
    # The stadium is convex and contains its centre, so the angle increases too.
    points = shape_positions("line", count, SPACING)
    assert np.all(np.diff(np.unwrap(np.arctan2(points[:, 1], points[:, 0]))) > 0.0)


@settings(max_examples=60, deadline=None)
@given(
    name=st.sampled_from(SHAPE_NAMES),
    count=st.sampled_from((12, 24, 48)),
    center=point,
    orientation=angle,
)
def test_center_and_orientation_translate_and_rotate(name, count, center, orientation):
    base = shape_positions(name, count, SPACING)
    moved = shape_positions(name, count, SPACING, center, orientation)
    c, s = math.cos(orientation), math.sin(orientation)
    expected = np.stack(
        [
            c * base[:, 0] - s * base[:, 1] + center[0],
            s * base[:, 0] + c * base[:, 1] + center[1],
        ],
        axis=1,
    )
    assert np.allclose(moved, expected, atol=1e-12)
    assert np.allclose(
        moved.mean(axis=0) - base.mean(axis=0) @ np.array([[c, s], [-s, c]]),
        center,
        atol=1e-9,
    )
    # Rigid motion: pairwise distances are unchanged, orientation stays CCW.
    assert np.allclose(
        np.linalg.norm(moved - moved[0], axis=1),
        np.linalg.norm(base - base[0], axis=1),
        atol=1e-9,
    )
    assert signed_area(moved) == pytest.approx(signed_area(base), rel=1e-9)


def test_orientation_is_counter_clockwise():
    # The circle's first desired position is at angle 0; a quarter turn puts it on +y.
    first = shape_positions("circle", 12, SPACING)[0]
    radius = 12 * SPACING / (2 * math.pi)
    assert np.allclose(first, (radius, 0.0), atol=1e-12)
    turned = shape_positions("circle", 12, SPACING, (1.0, 2.0), math.pi / 2)[0]
    assert np.allclose(turned, (1.0, 2.0 + radius), atol=1e-12)


# --- assignment -----------------------------------------------------------------------


def brute_force_costs(positions, desired):
    n = len(desired)
    return [
        sum(float(np.sum((positions[i] - desired[(i + k) % n]) ** 2)) for i in range(n))
        for k in range(n)
    ]


@settings(max_examples=100, deadline=None)
@given(
    count=st.integers(3, 16),
    seed=st.integers(0, 2**32 - 1),
)
def test_nearest_rotation_is_brute_force_argmin(count, seed):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-1, 1, (count, 2))
    desired = rng.uniform(-1, 1, (count, 2))
    k = nearest_rotation(positions, desired)
    assert 0 <= k < count
    costs = brute_force_costs(positions, desired)
    assert costs[k] <= min(costs) + 1e-12
    # assign() realises the same assignment the cost was computed for.
    assigned = assign(desired, k)
    for i in range(count):
        assert np.array_equal(assigned[i], desired[(i + k) % count])
    assert shape_rms_error_m(positions, assigned) == pytest.approx(
        math.sqrt(costs[k] / count), rel=1e-12
    )


@settings(max_examples=100, deadline=None)
@given(
    name=st.sampled_from(SHAPE_NAMES),
    count=st.sampled_from((12, 24, 48)),
    shift=st.integers(0, 47),
    center=point,
    orientation=angle,
    seed=st.integers(0, 2**32 - 1),
)
def test_nearest_rotation_recovers_shift(name, count, shift, center, orientation, seed):
    shift %= count
    desired = shape_positions(name, count, SPACING, center, orientation)
    rng = np.random.default_rng(seed)
    # Subunit i sits (noisily) at desired[(i + shift) % N].
    positions = np.roll(desired, -shift, axis=0) + rng.normal(0.0, 0.005, desired.shape)
    assert nearest_rotation(positions, desired) == shift
    assigned = assign(desired, shift)
    assert shape_rms_error_m(positions, assigned) < 0.02


@pytest.mark.parametrize("name, count", [c for c in CASES if buildable(*c)])
def test_exact_positions_have_zero_error(name, count):
    desired = shape_positions(name, count, SPACING, (0.3, -0.2), 0.4)
    k = nearest_rotation(desired, desired)
    assert k == 0
    assert shape_rms_error_m(desired, assign(desired, k)) == 0.0
    for shift in (1, count // 2, count - 1):
        positions = np.roll(desired, -shift, axis=0)
        k = nearest_rotation(positions, desired)
        assert k == shift
        assert shape_rms_error_m(positions, assign(desired, k)) == 0.0


def test_nearest_rotation_rejects_mismatched_counts():
    with pytest.raises(ValueError):
        nearest_rotation(np.zeros((5, 2)), np.zeros((6, 2)))


def test_shape_rms_error_value():
    positions = np.zeros((4, 2))
    assigned = np.array([[3.0, 4.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    assert shape_rms_error_m(positions, assigned) == pytest.approx(math.sqrt(25 / 4))


# --- fitting a shape to the current pose ----------------------------------------------


def rotate(points, angle_rad):
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return points @ np.array([[c, -s], [s, c]]).T


@settings(max_examples=60, deadline=None)
@given(
    name=st.sampled_from(SHAPE_NAMES),
    count=st.sampled_from((12, 18, 24)),
    shift=st.integers(0, 23),
    turn=angle,
    center=point,
)
def test_fit_shape_recovers_exact_placement(name, count, shift, turn, center):
    base = shape_positions(name, count, SPACING)
    turned = rotate(base, turn)
    positions = np.roll(turned, -(shift % count), axis=0) + np.asarray(center)
    fitted = fit_shape(positions, name, SPACING, center_m=center)
    assert fitted.shape == (count, 2)
    assert np.allclose(fitted, positions, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    name=st.sampled_from(SHAPE_NAMES),
    count=st.sampled_from((12, 15)),
    seed=st.integers(0, 2**32 - 1),
    explicit_center=st.booleans(),
)
def test_fit_shape_is_least_squares_over_shifts_and_turns(
    name, count, seed, explicit_center
):
    rng = np.random.default_rng(seed)
    # A noisy, randomly turned circle-ish pose: the loop before the shape is commanded.
    ring = rotate(shape_positions("circle", count, SPACING), rng.uniform(-4, 4))
    positions = ring + rng.normal(0.0, 0.05, ring.shape) + rng.uniform(-2, 2, 2)
    center = rng.uniform(-2, 2, 2) if explicit_center else positions.mean(axis=0)
    fitted = (
        fit_shape(positions, name, SPACING, center_m=center)
        if explicit_center
        else fit_shape(positions, name, SPACING)
    )
    cost = float(np.sum((fitted - positions) ** 2))
    base = shape_positions(name, count, SPACING)
    # The result is a rigid placement of the shape about the centre: some cyclic shift
    # of the base positions, turned by one angle.
    relative = fitted - center
    placements = []
    for k in range(count):
        rolled = np.roll(base, -k, axis=0)
        cross = rolled[:, 0] * relative[:, 1] - rolled[:, 1] * relative[:, 0]
        turn = math.atan2(float(np.sum(cross)), float(np.sum(rolled * relative)))
        placements.append(float(np.max(np.abs(rotate(rolled, turn) - relative))))
    assert min(placements) < 1e-9
    # No shift and turn on a 0.5° grid does better.
    turns = np.radians(np.arange(0.0, 360.0, 0.5))
    cos_t, sin_t = np.cos(turns)[:, None], np.sin(turns)[:, None]
    for k in range(count):
        rolled = np.roll(base, -k, axis=0)
        x = cos_t * rolled[None, :, 0] - sin_t * rolled[None, :, 1] + center[0]
        y = sin_t * rolled[None, :, 0] + cos_t * rolled[None, :, 1] + center[1]
        grid_cost = np.sum(
            (x - positions[None, :, 0]) ** 2 + (y - positions[None, :, 1]) ** 2, axis=1
        )
        assert cost <= grid_cost.min() + 1e-9


def test_fit_shape_default_center_is_centroid_of_subunits():
    rng = np.random.default_rng(3)
    positions = shape_positions("circle", 12, SPACING, (0.5, 0.2), 0.3)
    positions = positions + rng.normal(0.0, 0.03, positions.shape)
    assert np.allclose(
        fit_shape(positions, "triangle", SPACING),
        fit_shape(positions, "triangle", SPACING, center_m=positions.mean(axis=0)),
    )

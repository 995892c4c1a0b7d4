"""The calibration set: declared once, plausible, and refit from its points.

Each fitted parameter is refit here with the project's own fitting code
(``calibration.fit``) from its calibration point, and must land within 10 % of the
value ``RobotParameters`` declares: a changed model that moves a point shows here,
and the declared value cannot drift from what its point gives.
"""

import dataclasses

import pytest

from bcsr.launch.experiments import calibration, load
from bcsr.world.physics.parameters import RobotParameters


def test_the_set_is_small_declared_once_and_plausible() -> None:
    points = calibration.CALIBRATION_POINTS
    assert 0 < len(points) <= 5  # at most five behaviour points (SPEC §4)
    assert len({p.parameter for p in points}) == len(points)
    names = {f.name for f in dataclasses.fields(RobotParameters)}
    for point in points:
        assert point.parameter in names
        assert point.value == getattr(RobotParameters(), point.parameter)
        low, high = point.plausible
        assert low <= point.value <= high, point.parameter


def test_each_point_names_a_claim_its_experiment_makes() -> None:
    """A point is one of the results page's claims (so the page can mark it)."""
    for point in calibration.CALIBRATION_POINTS:
        module = load(point.experiment)
        conditions = {t.condition for t in module.trials(1, 0, False, "local")}
        assert {point.numerator, point.denominator} <= conditions
        assert calibration.is_calibration(point.experiment, point.claim)
        assert calibration.point_for(point.experiment, point.claim) is point
    assert not calibration.is_calibration("tracking", "alignment raises mean velocity")


@pytest.mark.parametrize(
    "point", calibration.CALIBRATION_POINTS, ids=lambda p: p.parameter
)
def test_each_fitted_value_refits_from_its_point(point) -> None:
    """Bisection on ±25 % of the declared value, two seeds: within 10 % of it."""
    steps: list[tuple[float, float]] = []
    fitted = calibration.fit(
        point,
        (0.75 * point.value, 1.25 * point.value),
        trials=2,
        relative_width=0.05,
        on_step=lambda value, measured: steps.append((value, measured)),
    )
    assert fitted == pytest.approx(point.value, rel=calibration.REFIT_TOLERANCE)
    # The measure moved monotonically across the bracket (else bisection is blind).
    ends = sorted(steps[:2])
    assert (ends[0][1] - point.target) * (ends[1][1] - point.target) < 0


def test_a_bracket_that_misses_on_one_side_is_refused() -> None:
    """No value within it fits: a wrong mechanism or range, said as such."""
    point = calibration.CALIBRATION_POINTS[0]
    impossible = dataclasses.replace(point, target=5.0)  # no ring gets 5× faster
    with pytest.raises(ValueError, match="same side"):
        calibration.fit(impossible, (0.4, 0.5), trials=1)

"""The calibration set: each parameter the paper lacks, fitted on one named point.

Every parameter of the model is one of three kinds (``docs/physics.md``, Parameters):
given by the paper, estimated from first principles or the literature with its source,
or fitted here on one named behaviour point. A fitted point is hit by construction; it
is not evidence. Every other claim on the results page is validation, predicted by the
frozen set.

The set was frozen before any validation run. ``fit`` refits a parameter from its point
with the same experiment code the results page uses, so a test can check that the
declared value is what its point gives (within ``REFIT_TOLERANCE``).
"""

from dataclasses import dataclass

REFIT_TOLERANCE = 0.10
"""A refit lands within 10 % of the declared value (the trials' spread and the
bisection's stopping width both sit well inside it)."""


@dataclass(frozen=True)
class CalibrationPoint:
    """One fitted parameter and the one paper figure it was fitted on."""

    parameter: str
    """A ``RobotParameters`` field."""
    value: float
    """The declared (frozen) value, what ``RobotParameters`` holds."""
    plausible: tuple[float, float]
    """The physically plausible range; a fit outside it is a wrong mechanism."""
    plausible_why: str
    experiment: str
    """The experiment (``bcsr experiment NAME``) whose claim is the point."""
    claim: str
    """The claim's text as that experiment states it: hit by construction."""
    paper: str
    """The paper's figure it was fitted to, with its place in the paper."""
    target: float
    """That figure as a number: what ``fit`` aims the experiment's measure at."""


CALIBRATION_POINTS: tuple[CalibrationPoint, ...] = ()
"""The declared set (at most five behaviour points beyond §II-A and Fig 7)."""


def is_calibration(experiment: str, claim: str) -> bool:
    """Whether ``claim`` of ``experiment`` is a calibration point (not validation)."""
    return any(
        p.experiment == experiment and p.claim == claim for p in CALIBRATION_POINTS
    )


def point_for(experiment: str, claim: str) -> CalibrationPoint | None:
    """The calibration point that is ``claim`` of ``experiment``, if it is one."""
    for point in CALIBRATION_POINTS:
        if point.experiment == experiment and point.claim == claim:
            return point
    return None

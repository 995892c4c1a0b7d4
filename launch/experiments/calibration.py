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

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from bcsr.launch.experiments import load
from bcsr.launch.experiments.runner import run_trials
from bcsr.launch.experiments.trials import Outcome
from bcsr.world.physics.parameters import RobotParameters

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
    numerator: str
    """The condition whose mean speed is divided ..."""
    denominator: str
    """... by this condition's: the measure is that ratio (both points are ratios)."""


def mean_speed_ratio(outcomes: Sequence[Outcome], point: CalibrationPoint) -> float:
    """The point's measure: the numerator condition's mean speed over the other's."""

    def mean_speed(condition: str) -> float:
        speeds = [
            o.summary["mean_speed_mps"]
            for o in outcomes
            if o.condition == condition and o.error is None
        ]
        if not speeds:
            raise RuntimeError(f"no trial of {condition!r} finished")
        return float(np.mean(speeds))

    return mean_speed(point.numerator) / mean_speed(point.denominator)


def measure(
    point: CalibrationPoint,
    value: float,
    trials: int = 5,
    workers: int | None = None,
) -> float:
    """The point's measure with its parameter at ``value`` (everything else frozen).

    Runs the point's experiment as ``bcsr experiment`` does, its two conditions only,
    over ``trials`` seeds from 0.
    """
    module = load(point.experiment)
    chosen = []
    for trial in module.trials(trials, 0, False, "local"):
        if trial.condition not in (point.numerator, point.denominator):
            continue
        robot_params = dict(trial.options.robot_params)
        robot_params[point.parameter] = value
        options = replace(trial.options, robot_params=robot_params)
        chosen.append(replace(trial, options=options))
    outcomes, interrupted = run_trials(
        chosen, workers, label=f"{point.parameter} = {value:.4g}"
    )
    if interrupted:
        raise KeyboardInterrupt
    return mean_speed_ratio(outcomes, point)


def fit(
    point: CalibrationPoint,
    bracket: tuple[float, float] | None = None,
    trials: int = 5,
    relative_width: float = 0.02,
    workers: int | None = None,
    on_step: Callable[[float, float], None] | None = None,
) -> float:
    """The parameter value at which the point's measure meets its target.

    Bisection within ``bracket`` (the plausible range by default) until the bracket
    is narrower than ``relative_width`` of its middle. The measure must move
    monotonically across the bracket (each point's does: more weight carried is
    slower, more soft drag makes jamming gain more); a bracket whose two ends both
    miss on the same side is a wrong mechanism or range, and a ValueError says so.
    ``on_step`` sees each (value, measure) as it is tried.
    """
    low, high = bracket or point.plausible

    def error(value: float) -> float:
        measured = measure(point, value, trials, workers)
        if on_step is not None:
            on_step(value, measured)
        return measured - point.target

    error_low, error_high = error(low), error(high)
    if error_low * error_high > 0:
        raise ValueError(
            f"{point.parameter}: the measure misses {point.target} on the same side "
            f"at both {low:.4g} and {high:.4g}: no value within them fits"
        )
    while high - low > relative_width * 0.5 * (high + low):
        middle = 0.5 * (low + high)
        error_middle = error(middle)
        if error_middle * error_low > 0:
            low, error_low = middle, error_middle
        else:
            high, error_high = middle, error_middle
    # The value where the straight line between the last two ends meets the target.
    return low + (high - low) * error_low / (error_low - error_high)


STOWED_LOAD_SHARE = CalibrationPoint(
    parameter="stowed_load_share",
    value=RobotParameters.stowed_load_share,
    plausible=(0.05, 1.0),
    plausible_why="a share of a weight: within (0, 1]; 1 is a ring that takes no "
    "weight off its stowed subunits",
    experiment="failures",
    claim="6 failed: about 40 % slower",
    paper="§V-F: with six subunits failed, the average velocity is reduced by 40 %",
    target=0.6,
    numerator="6 failed",
    denominator="0 failed",
)


CALIBRATION_POINTS: tuple[CalibrationPoint, ...] = (STOWED_LOAD_SHARE,)
"""The declared set (at most five behaviour points beyond §II-A and Fig 7), in the
order they are fitted: each fit runs with the ones before it at their values."""


@dataclass(frozen=True)
class RejectedMechanism:
    """A mechanism fitted on a calibration point and rejected by held-out data."""

    mechanism: str
    fitted_on: str
    value: str
    rejected_by: str


REJECTED_MECHANISMS: tuple[RejectedMechanism, ...] = (
    RejectedMechanism(
        "one global vibration slip speed (lifters' friction falls with drift below it)",
        "Fig 13, 2 failed (v/v0 = 0.73)",
        "v_s = 6.45 cm/s",
        "Fig 10: the alignment gain fell from 2.12 to 1.06 (target ≥ 1.2); and 6.45 "
        "cm/s is twenty times what two coin motors shake a subunit at",
    ),
    RejectedMechanism(
        "the load share λ also while soft (stowed subunits on a soft ring keep λ of "
        "their weight)",
        "Fig 13, 6 failed (v/v0 = 0.6)",
        "λ = 0.28, with failed subunits at 1.6 N",
        "Fig 10: the alignment gain fell from 2.12 to 1.12; and the soft failure run "
        "(bcsr sim --align --fail 3,9, seed 2) kept only 0.51 of its speed",
    ),
    RejectedMechanism(
        "the soft band presses a share σ of its subunits' weight onto the floor "
        "(§II-B: it raises the robot/surface friction)",
        "Fig 10, +20 % from jamming",
        "σ = 0.74",
        "Fig 8: every pull read 0 N (jammed ≥ 2× unjammed and ≥ 8 N missed); Fig 11: "
        "v(96)/v(12) = 0.52 [0.49, 0.55] (target 0.55-0.75); Fig 10: no trial "
        "without alignment arrived (0.40 cm/s)",
    ),
    RejectedMechanism(
        "the soft band lifts the driving whegs (§II-B), taking a share of their "
        "traction and grip",
        "Fig 10, +20 % from jamming",
        "none: the gain was 1.03 at a share of 0 and 1.01 at 0.4",
        "its own calibration point: no share within [0, 0.4] reaches 1.2, so the "
        "mechanism is not what Fig 10 measures",
    ),
)
"""Rejected mechanisms, with what rejected them (``bcsr results`` lists them)."""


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

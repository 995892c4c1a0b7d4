"""How sure a measured figure is: a 95 % percentile bootstrap over the trials.

Every figure a claim judges is a statistic of its trials (a mean, a ratio of two
conditions' means, the worst trial). ``bootstrap`` resamples each condition's trials
independently, with replacement and at its own size, recomputes the statistic on every
resample, and takes the 2.5th and 97.5th percentiles of what it gets. The generator is
seeded, so the same trials always give the same interval.

``judge`` then compares the interval, not the point, with the claim's tolerance: the
whole interval inside is reproduced, the whole interval outside is not, and one that
straddles an edge is indeterminate (more trials would tell, and it does not count as
reproduced).
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

RESAMPLES = 2000
"""Resamples per interval: the 2.5th and 97.5th percentiles then rest on 50 resamples
each side, and a claim takes milliseconds."""
CONFIDENCE = 0.95
SEED = 0
"""One fixed seed for every interval: rerunning the analysis gives the same page."""
LEAST_TRIALS = 2
"""A condition with fewer trials has no spread to resample: its interval is unknown."""

REPRODUCED = "reproduced"
INDETERMINATE = "indeterminate"
NOT_REPRODUCED = "not reproduced"
STATUSES = (REPRODUCED, INDETERMINATE, NOT_REPRODUCED)

Statistic = Callable[..., np.ndarray]
"""Takes one array per condition, shaped (resamples, trials of that condition), and
returns one value per resample. The point estimate is the same function on the
trials themselves (one "resample" of each)."""


@dataclass(frozen=True)
class Estimate:
    """A measured figure and its 95 % interval over the trials (NaN: unknown)."""

    value: float
    low: float
    high: float

    @property
    def known(self) -> bool:
        """Whether the interval could be computed (enough trials, finite values)."""
        return all(math.isfinite(x) for x in (self.value, self.low, self.high))

    def interval(self, digits: int = 2) -> str:
        """The interval as text, ``[0.70, 0.76]``, or why there is none."""
        if not math.isfinite(self.value):
            return ""
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            return "[no interval]"
        return f"[{self.low:.{digits}f}, {self.high:.{digits}f}]"

    def text(self, digits: int = 2, unit: str = "") -> str:
        """The figure with its interval, ``0.73 [0.70, 0.76]`` (units after both)."""
        if not math.isfinite(self.value):
            return "no data"
        suffix = f" {unit}" if unit else ""
        return f"{self.value:.{digits}f} {self.interval(digits)}{suffix}"


def bootstrap(
    statistic: Statistic,
    *groups: Sequence[float],
    resamples: int = RESAMPLES,
    seed: int = SEED,
) -> Estimate:
    """``statistic`` of ``groups`` (one sequence of trial values per condition).

    Each group is resampled on its own: conditions are independent runs. NaN for a
    statistic with an empty group; a NaN interval when a group has under two trials
    or some resample's statistic is not finite (a zero denominator, say).
    """
    arrays = [np.asarray(group, dtype=float) for group in groups]
    if not arrays or any(len(a) == 0 or not np.all(np.isfinite(a)) for a in arrays):
        return Estimate(math.nan, math.nan, math.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = float(np.asarray(statistic(*[a[np.newaxis, :] for a in arrays]))[0])
        if any(len(a) < LEAST_TRIALS for a in arrays):
            return Estimate(value, math.nan, math.nan)
        generator = np.random.default_rng(seed)
        resampled = [
            a[generator.integers(0, len(a), size=(resamples, len(a)))] for a in arrays
        ]
        values = np.asarray(statistic(*resampled), dtype=float)
    if not math.isfinite(value) or not np.all(np.isfinite(values)):
        return Estimate(value, math.nan, math.nan)
    tail = (1.0 - CONFIDENCE) / 2.0
    low, high = np.quantile(values, [tail, 1.0 - tail])
    # The percentiles of a skewed statistic (a worst trial) can leave out the figure
    # itself; an interval that does not hold its own point would read as an error.
    return Estimate(value, min(float(low), value), max(float(high), value))


def mean(values: np.ndarray) -> np.ndarray:
    """Each resample's mean (a statistic of one group)."""
    return values.mean(axis=1)


def ratio_of_means(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    """Each resample's mean of the first group over the mean of the second."""
    return numerator.mean(axis=1) / denominator.mean(axis=1)


def difference_of_means(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Each resample's mean of the first group less that of the second."""
    return first.mean(axis=1) - second.mean(axis=1)


def worst(values: np.ndarray) -> np.ndarray:
    """Each resample's largest value: the worst trial of a "≤ in every trial" claim."""
    return values.max(axis=1)


def judge(
    estimate: Estimate,
    low: float = -math.inf,
    high: float = math.inf,
    strict: bool = False,
) -> str:
    """Whether ``estimate``'s interval lies within [low, high], outside, or across.

    ``strict``: the bounds themselves are outside (a claim of ``> 0``, not ``≥ 0``).
    No figure at all is not reproduced; a figure without an interval is
    indeterminate.
    """
    if not math.isfinite(estimate.value):
        return NOT_REPRODUCED
    if not estimate.known:
        return INDETERMINATE
    if strict:
        inside = low < estimate.low and estimate.high < high
        outside = estimate.high <= low or estimate.low >= high
    else:
        inside = low <= estimate.low and estimate.high <= high
        outside = estimate.high < low or estimate.low > high
    if inside:
        return REPRODUCED
    return NOT_REPRODUCED if outside else INDETERMINATE


def all_of(*statuses: str) -> str:
    """A claim of several figures: any one outside fails it, all inside pass it."""
    if not statuses or NOT_REPRODUCED in statuses:
        return NOT_REPRODUCED
    if all(status == REPRODUCED for status in statuses):
        return REPRODUCED
    return INDETERMINATE

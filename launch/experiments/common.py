"""Helpers the experiments share: trial seeds, grouping outcomes, figure set-up."""

from collections.abc import Iterable
from pathlib import Path

from bcsr.launch.experiments.report import mean_std
from bcsr.launch.experiments.trials import Outcome


def seeds(trials: int, first_seed: int) -> range:
    """The seeds of ``trials`` trials: consecutive from ``first_seed``."""
    return range(first_seed, first_seed + trials)


def by_condition(
    outcomes: Iterable[Outcome], runtime: str | None = None
) -> dict[str, list[Outcome]]:
    """Outcomes grouped by condition (in first-seen order), failed trials left out."""
    groups: dict[str, list[Outcome]] = {}
    for outcome in outcomes:
        if outcome.error is not None:
            continue
        if runtime is not None and outcome.trial.runtime != runtime:
            continue
        groups.setdefault(outcome.condition, []).append(outcome)
    return groups


def figure_values(outcomes: list[Outcome], key: str) -> list[float]:
    """``summary[key]`` of each outcome that has it."""
    return [float(o.summary[key]) for o in outcomes if o.summary.get(key) is not None]


def mean_of(outcomes: list[Outcome], key: str) -> float:
    """Mean of ``summary[key]`` over the outcomes."""
    return mean_std(figure_values(outcomes, key))[0]


def errors(outcomes: Iterable[Outcome]) -> list[str]:
    """A line for each trial that failed to run."""
    return [
        f"trial {o.condition} seed {o.trial.seed} failed to run: "
        f"{(o.error or '').strip().splitlines()[-1]}"
        for o in outcomes
        if o.error is not None
    ]


def pyplot():
    """Matplotlib's pyplot on the file-only Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(figure, path: Path) -> str:
    """Write ``figure`` to ``path`` and return the file's name."""
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    pyplot().close(figure)
    return path.name


def ratio(numerator: float, denominator: float) -> float:
    """Numerator / denominator, NaN where the denominator is zero or missing."""
    if not denominator or denominator != denominator:
        return float("nan")
    return numerator / denominator


def within(value: float, low: float, high: float) -> bool:
    """Low ≤ value ≤ high (False for NaN)."""
    return low <= value <= high

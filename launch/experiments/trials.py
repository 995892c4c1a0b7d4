"""One trial of an experiment: what to run, and what it left behind.

A trial is plain data (``Trial``) so that a pool of worker processes can run trials side
by side; ``bcsr.launch.experiments.runner.run_trial`` runs one in whichever process it
lands in, and returns an ``Outcome`` of plain numbers and short series, small enough
to send back.
"""

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bcsr.world.scenario import ScenarioOptions

SERIES_POINTS = 400
"""Longest series an outcome keeps (evenly thinned): enough for any figure's curve."""


@dataclass(frozen=True)
class Trial:
    """One run: an experiment's condition, its seed, and how to run it.

    ``procedure`` names a function of ``bcsr.launch.experiments.procedures`` taking
    ``options`` and ``parameters``; the default runs the scenario as ``bcsr sim`` does.
    """

    experiment: str
    condition: str
    seed: int
    options: ScenarioOptions
    procedure: str = "scenario"
    parameters: dict[str, Any] = field(default_factory=dict)
    runtime: str = "local"


@dataclass
class Outcome:
    """What one trial measured: its summary figures and thinned time series."""

    trial: Trial
    summary: dict[str, Any]
    series: dict[str, list[float]]
    wall_time_s: float = 0.0
    error: str | None = None

    @property
    def condition(self) -> str:
        """The trial's condition label."""
        return self.trial.condition


def thin(values: list[float], points: int = SERIES_POINTS) -> list[float]:
    """``values`` evenly thinned to at most ``points``, keeping the last."""
    if len(values) <= points:
        return [float(v) for v in values]
    keep = np.linspace(0, len(values) - 1, points).round().astype(int)
    return [float(values[i]) for i in keep]

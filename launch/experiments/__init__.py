"""The paper's experiments as commands (``bcsr experiment NAME``).

One module per experiment, each with ``trials`` (what to run), ``analyse`` (the table
and the paper's claims against what was measured) and ``figures``. They share one
parameter set: the defaults of ``bcsr.world.physics.parameters``, never changed per
experiment.
"""

import importlib
from types import ModuleType

EXPERIMENTS = (
    "tracking",
    "scaling",
    "failures",
    "corridor",
    "shapes",
    "grasp",
    "compression",
)
"""Every experiment, in the paper's order of results pages (``docs/results.md``)."""


def load(name: str) -> ModuleType:
    """The module of experiment ``name``."""
    if name not in EXPERIMENTS:
        raise ValueError(
            f"unknown experiment {name!r}; expected one of {', '.join(EXPERIMENTS)}"
        )
    return importlib.import_module(f"{__name__}.{name}")

"""``corridor`` (Fig 12): through a corridor narrower than the robot.

From a line and from a circle, with the lifters' 0.2 Hz rocking and, as an ablation,
without it.

A trial passes when the robot reaches the target 0.5 m past the corridor's exit
within the time limit (the stop condition can only be met by coming through).

A line start points into the corridor, as the paper uses it ("a line shape can be used
to ... pass through a narrow corridor", §V-C): its trials take the first seeds from
``--seed`` on whose initial rotation lays the line within 10° of the corridor's axis.
A circle start takes every seed (a circle's rotation only moves its subunits round).
"""

import math

from dataclasses import replace
from pathlib import Path

import numpy as np

from launch.experiments import common
from launch.experiments.report import Claim, Findings, mean_std
from launch.experiments.trials import Outcome, Trial
from world.arenas.corridor import Corridor
from world.scenario import ScenarioOptions
from world.simulation import initial_rotation_rad

NAME = "corridor"
TITLE = "Narrow corridor (Fig 12)"
RUNTIMES = ("local",)

WIDTH_M = 0.4
"""Narrower than the 12-subunit circle's 0.69 m outer diameter (the default arena's)."""
MAX_TIME_S = 600.0
"""Ten minutes: a rocking line that passes takes 5 to 7 here; one not through by then
has stopped getting nearer."""
QUICK_CONDITIONS = ("line, rocking", "line, no rocking")
"""--quick runs the line start only, with the full time limit (rocking needs it)."""
LINE_AXIS_TOLERANCE_RAD = math.radians(10.0)
LINE_ALONG_CORRIDOR_RAD = (math.pi / 2.0, 3.0 * math.pi / 2.0)
"""Rotations that lay the line start (along y unrotated) along the corridor's x axis."""


def line_seeds(count: int, first_seed: int) -> list[int]:
    """The first ``count`` seeds from ``first_seed`` that point a line into the corridor."""
    seeds, seed = [], first_seed
    while len(seeds) < count:
        rotation = initial_rotation_rad(seed)
        off_axis = min(
            abs((rotation - axis + math.pi) % (2.0 * math.pi) - math.pi)
            for axis in LINE_ALONG_CORRIDOR_RAD
        )
        if off_axis <= LINE_AXIS_TOLERANCE_RAD:
            seeds.append(seed)
        seed += 1
    return seeds
BASE = ScenarioOptions(arena="corridor", corridor_width_m=WIDTH_M)
CONDITIONS = {
    "line, rocking": replace(BASE, start="line", rock=True),
    "circle, rocking": replace(BASE, start="circle", rock=True),
    "line, no rocking": replace(BASE, start="line", rock=False),
    "circle, no rocking": replace(BASE, start="circle", rock=False),
}
PASS_TRIALS = 4
"""Rocking must pass in at least 4 of 5 trials (issue #5), scaled to --trials."""


def trials(count: int, first_seed: int, quick: bool, runtime: str) -> list[Trial]:
    """Every start, with and without rocking, at every seed."""
    return [
        Trial(NAME, condition, seed, replace(options, seed=seed, max_time_s=MAX_TIME_S))
        for condition, options in CONDITIONS.items()
        if not quick or condition in QUICK_CONDITIONS
        for seed in (
            line_seeds(count, first_seed)
            if options.start == "line"
            else common.seeds(count, first_seed)
        )
    ]


def analyse(outcomes: list[Outcome], quick: bool, runtime: str) -> Findings:
    """Pass rate and time of each condition; rocking against none."""
    groups = common.by_condition(outcomes)
    rows, passed = [], {}
    for condition in CONDITIONS:
        if condition not in groups:
            continue
        group = groups[condition]
        through = [o for o in group if o.summary.get("reached")]
        passed[condition] = (len(through), len(group))
        time_mean, time_std = mean_std([o.summary["time_s"] for o in through])
        rows.append([condition, len(group), len(through), time_mean, time_std])
    needed = {c: -(-PASS_TRIALS * n // 5) for c, (_, n) in passed.items()}
    starts = ("line, rocking", "circle, rocking")
    rocking_passes = all(c in passed and passed[c][0] >= needed[c] for c in starts)
    rocking_better = sum(passed[c][0] for c in passed if "no rocking" not in c) > sum(
        passed[c][0] for c in passed if "no rocking" in c
    )
    stuck_why = (
        "From a circle, the loop flattens against the barrier with its front row "
        "spanning the entrance. Flattened, nearly every subunit faces along the "
        "travel (NA 0.82), so none is a lifter and rocking has nobody to rock; the "
        "subunits in front of the opening could advance only if the chain stretches "
        "or its ends slide inward along the wall against the whole robot's push. "
        "From a line, the rocking lifters inch it in, but some trials stall part "
        "way. The real membrane is elastic (the paper's abstract: an elastic "
        "toroidal membrane) and stretches into an opening; the model's hinged "
        "links are inextensible."
    )
    claims = [
        Claim(
            "passes a corridor narrower than the robot with 0.2 Hz rocking",
            "passes from line and circle starts",
            f"rocking passes ≥ {PASS_TRIALS} of 5 trials from both starts",
            ", ".join(f"{c}: {passed[c][0]}/{passed[c][1]}" for c in starts if c in passed),
            rocking_passes,
            stuck_why,
        ),
        Claim(
            "rocking helps",
            "rocking prevents getting stuck",
            "more passes with rocking than without",
            f"{sum(p for c, (p, _) in passed.items() if 'no rocking' not in c)} with, "
            f"{sum(p for c, (p, _) in passed.items() if 'no rocking' in c)} without",
            rocking_better,
            stuck_why,
        ),
    ]
    return Findings(
        NAME,
        TITLE,
        ["condition", "trials", "passed", "time s (passed)", "std s"],
        rows,
        claims,
        notes=common.errors(outcomes),
        settings={"corridor width m": WIDTH_M, "time limit s": MAX_TIME_S},
    )


def figures(outcomes: list[Outcome], findings: Findings, out: Path) -> list[str]:
    """Where each condition's first trial ended, with the corridor's walls."""
    plt = common.pyplot()
    groups = common.by_condition(outcomes)
    figure, panels = plt.subplots(
        1, len(CONDITIONS), figsize=(4 * len(CONDITIONS), 3.6)
    )
    walls = Corridor(WIDTH_M).walls()
    for axes, condition in zip(np.atleast_1d(panels), CONDITIONS, strict=True):
        if condition not in groups:
            axes.axis("off")
            continue
        for start, end in walls:
            axes.plot([start[0], end[0]], [start[1], end[1]], "k-", lw=2)
        for outcome in groups.get(condition, []):
            positions = np.array(outcome.summary["final_positions_m"])
            closed = np.vstack([positions, positions[:1]])
            colour = "#55a868" if outcome.summary.get("reached") else "#c44e52"
            axes.plot(*closed.T, "-o", ms=3, color=colour, alpha=0.6)
        target = Corridor(WIDTH_M).default_target_m
        axes.plot(*target, "r*", ms=10)
        axes.set_xlim(-0.6, 2.4)
        axes.set_ylim(-0.9, 0.9)
        axes.set_aspect("equal")
        axes.set_title(condition, fontsize=10)
    figure.suptitle("Final positions (green: passed, red: stuck)")
    return [common.save(figure, out / "corridor.png")]

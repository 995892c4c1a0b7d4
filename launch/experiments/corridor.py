"""``corridor`` (Fig 12): through a corridor narrower than the robot.

From a line and from a circle, with the lifters' 0.2 Hz rocking and, as an ablation,
without it.

A trial passes when, within the time limit, the robot reaches a target placed so far
past the exit that, when its front gets there (Algorithm 1's stop), its tail has come
through too, and every subunit is indeed past the exit then.

A line start points into the corridor, as the paper uses it ("a line shape can be used
to ... pass through a narrow corridor", §V-C): its trials take the first seeds from
``--seed`` on whose initial rotation lays the line within 10° of the corridor's axis.
A circle start takes every seed (a circle's rotation only moves its subunits round).
"""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from bcsr.launch.experiments import common
from bcsr.launch.experiments.intervals import (
    NOT_REPRODUCED,
    all_of,
    bootstrap,
    judge,
)
from bcsr.launch.experiments.report import Findings, judged, mean_std
from bcsr.launch.experiments.trials import Outcome, Trial
from bcsr.world.physics.arenas.corridor import Corridor
from bcsr.world.physics.simulation import initial_rotation_rad
from bcsr.world.scenario import ScenarioOptions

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
    """The first ``count`` seeds from ``first_seed`` that aim a line at the corridor."""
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


ARENA = Corridor(WIDTH_M)
THROUGH_MARGIN_M = 1.5
"""The target's distance past the exit: a 12-subunit line's 1 m length plus the
stop condition's 15 cm and room to spare, so arriving means the whole robot is out."""
TARGET_M = (ARENA.exit_x_m + THROUGH_MARGIN_M, 0.0)
BASE = ScenarioOptions(arena="corridor", corridor_width_m=WIDTH_M, target_m=TARGET_M)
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


def came_through(outcome: Outcome) -> bool:
    """Reached the target with every subunit past the corridor's exit."""
    if outcome.error or not outcome.summary.get("reached"):
        return False
    positions = np.asarray(outcome.summary["final_positions_m"])
    return bool(positions[:, 0].min() > ARENA.exit_x_m)


def _least_rate(*passes: np.ndarray) -> np.ndarray:
    """Per resample, the lowest pass rate over the conditions."""
    return np.min([p.mean(axis=1) for p in passes], axis=0)


def _gains(*pairs: np.ndarray) -> np.ndarray:
    """Per resample, each start's pass rate with rocking less that without."""
    return np.array(
        [
            pairs[i].mean(axis=1) - pairs[i + 1].mean(axis=1)
            for i in range(0, len(pairs), 2)
        ]
    )


def analyse(outcomes: list[Outcome], quick: bool, runtime: str) -> Findings:
    """Pass rate and time of each condition; rocking against none."""
    groups = common.by_condition(outcomes)
    rows, passed = [], {}
    for condition in CONDITIONS:
        if condition not in groups:
            continue
        group = groups[condition]
        through = [o for o in group if came_through(o)]
        # A trial that failed to run counts as not through.
        planned = sum(o.condition == condition for o in outcomes)
        passed[condition] = (len(through), planned)
        time_mean, time_std = mean_std([o.summary["time_s"] for o in through])
        progress, _ = mean_std(
            [
                o.summary["initial_distance_m"] - o.summary["final_distance_m"]
                for o in group
            ]
        )
        rows.append([condition, planned, len(through), time_mean, time_std, progress])
    # Each planned trial as passed (1) or not (0): a trial that failed to run is a 0.
    through_by = {
        condition: [
            float(came_through(o)) for o in outcomes if o.condition == condition
        ]
        for condition in passed
    }
    starts = ("line, rocking", "circle, rocking")
    ran_starts = [c for c in starts if c in passed]
    least_rate = bootstrap(_least_rate, *[through_by[c] for c in ran_starts])
    # Rocking against none start by start, where both ran: never worse, once better.
    compared = {
        start: (passed[f"{start}, rocking"], passed[f"{start}, no rocking"])
        for start in ("line", "circle")
        if f"{start}, rocking" in passed and f"{start}, no rocking" in passed
    }
    pairs = [
        through_by[f"{start}, {rocking}"]
        for start in compared
        for rocking in ("rocking", "no rocking")
    ]
    least_gain = bootstrap(lambda *p: _gains(*p).min(axis=0), *pairs)
    most_gain = bootstrap(lambda *p: _gains(*p).max(axis=0), *pairs)
    stuck_why = (
        "The robot reaches the barrier and its front enters the opening, then it "
        "stalls with one side hooked on the entrance's corner: the part in the "
        "corridor pulls, the part outside presses on the barrier beside the "
        "opening. The stall is the shape and the drive, not friction at the wall: "
        "with frictionless walls the line and the circle still stall at the mouth "
        "for 300 s. A line does not stay a line: its rear tip pushes along the "
        "line, the soft rows bow, and it swells into a loop that turns broadside "
        "(NA 0.17 → 0.45 in 40 s for a line aligned with the travel on the open "
        "floor, with or without rocking, and with or without the joints' spring "
        "toward the circle). Even with no barrier, a circle takes 264 s to reach "
        "the corridor's target, so the 300 s bar leaves squeezing through almost "
        "nothing. The real membrane is elastic (the paper's abstract) and "
        "stretches and wraps into an opening; the model's hinged links are "
        "inextensible."
    )
    claims = [
        judged(
            "passes a corridor narrower than the robot with 0.2 Hz rocking",
            "passes from line and circle starts",
            f"rocking passes ≥ {PASS_TRIALS} of 5 trials from both starts",
            ", ".join(f"{c}: {passed[c][0]}/{passed[c][1]}" for c in ran_starts)
            + f"; least pass rate {least_rate.text()}",
            judge(least_rate, low=PASS_TRIALS / 5)
            if len(ran_starts) == len(starts)
            else NOT_REPRODUCED,
            least_rate,
            stuck_why,
        ),
        judged(
            "rocking helps",
            "rocking prevents getting stuck",
            "a higher pass rate with rocking than without, from each start run",
            "; ".join(
                f"{start}: {w[0]}/{w[1]} with, {wo[0]}/{wo[1]} without"
                for start, (w, wo) in compared.items()
            )
            + f"; pass rate gained, least {least_gain.text()}, "
            f"most {most_gain.text()}"
            if compared
            else "no start ran both",
            all_of(
                judge(least_gain, low=0.0),
                judge(most_gain, low=0.0, strict=True),
            )
            if compared
            else NOT_REPRODUCED,
            least_gain,
            stuck_why if compared else "",
        ),
    ]
    return Findings(
        NAME,
        TITLE,
        ["condition", "trials", "passed", "time s (passed)", "std s", "progress m"],
        rows,
        claims,
        notes=[
            "Without rocking a line still creeps: only its two tips face along the "
            "travel (2 × 1.6 N of drive) against its ten vibrating lifters (10 × "
            "0.76 N kinetic), but a vibrating contact has no stiction, so it moves "
            "at the speed where their friction, regularised by the vibration, "
            "balances the tips' drive. Rocking lifters drive forward and back in "
            "phase at 0.2 Hz (§III-A-b)."
        ]
        + common.errors(outcomes),
        settings={
            "corridor width m": WIDTH_M,
            "target m past the exit": THROUGH_MARGIN_M,
            "time limit s": MAX_TIME_S,
        },
    )


def figures(outcomes: list[Outcome], findings: Findings, out: Path) -> list[str]:
    """Where each condition's first trial ended, with the corridor's walls."""
    plt = common.pyplot()
    groups = common.by_condition(outcomes)
    figure, panels = plt.subplots(
        1, len(CONDITIONS), figsize=(4 * len(CONDITIONS), 3.6)
    )
    walls = ARENA.walls()
    for axes, condition in zip(np.atleast_1d(panels), CONDITIONS, strict=True):
        if condition not in groups:
            axes.axis("off")
            continue
        for start, end in walls:
            axes.plot([start[0], end[0]], [start[1], end[1]], "k-", lw=2)
        for outcome in groups.get(condition, []):
            positions = np.array(outcome.summary["final_positions_m"])
            closed = np.vstack([positions, positions[:1]])
            colour = "#55a868" if came_through(outcome) else "#c44e52"
            axes.plot(*closed.T, "-o", ms=3, color=colour, alpha=0.6)
        axes.plot(*TARGET_M, "r*", ms=10)
        axes.set_xlim(-0.6, TARGET_M[0] + 0.3)
        axes.set_ylim(-0.9, 0.9)
        axes.set_aspect("equal")
        axes.set_title(condition, fontsize=10)
    figure.suptitle("Final positions (green: passed, red: stuck)")
    return [common.save(figure, out / "corridor.png")]

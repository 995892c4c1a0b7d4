"""``shapes`` (Fig 9): circle, line, C and triangle by the shape law, eqs (8)-(11).

Each trial starts from a circle at the seed's rotation and runs until the shape
settles (no subunit moves for the settling time) or the time limit.
"""

from pathlib import Path

import numpy as np

from bcsr.launch.experiments import common
from bcsr.launch.experiments.intervals import bootstrap, judge, worst
from bcsr.launch.experiments.report import Findings, judged, mean_std
from bcsr.launch.experiments.trials import Outcome, Trial
from bcsr.world.coordinator.shapes import SHAPE_NAMES
from bcsr.world.scenario import ScenarioOptions

NAME = "shapes"
TITLE = "Shape formation (Fig 9)"
RUNTIMES = ("local",)

RMS_TARGET_M = 0.05
MAX_TIME_S = 300.0
QUICK_MAX_TIME_S = 120.0


def trials(count: int, first_seed: int, quick: bool, runtime: str) -> list[Trial]:
    """Each shape at each seed."""
    limit = QUICK_MAX_TIME_S if quick else MAX_TIME_S
    return [
        Trial(
            NAME, shape, seed, ScenarioOptions(shape=shape, seed=seed, max_time_s=limit)
        )
        for shape in SHAPE_NAMES
        for seed in common.seeds(count, first_seed)
    ]


def analyse(outcomes: list[Outcome], quick: bool, runtime: str) -> Findings:
    """Final RMS error and time of each shape."""
    groups = common.by_condition(outcomes)
    rows, worst_rms = [], {}
    for shape in SHAPE_NAMES:
        group = groups.get(shape, [])
        rms = common.figure_values(group, "final_shape_rms_m")
        rms_mean, rms_std = mean_std(rms)
        time_mean, time_std = mean_std([o.summary["time_s"] for o in group])
        settled = sum(bool(o.summary.get("reached")) for o in group)
        # In centimetres: the claim's figure is the worst trial's.
        worst_rms[shape] = bootstrap(worst, [100 * value for value in rms])
        rows.append(
            [
                shape,
                len(group),
                settled,
                100 * rms_mean,
                100 * rms_std,
                time_mean,
                time_std,
            ]
        )
    claims = [
        judged(
            f"forms the {shape}",
            "formed (Fig 9)",
            f"final RMS error ≤ {100 * RMS_TARGET_M:.0f} cm in every trial",
            f"worst trial {worst_rms[shape].text(1, 'cm')}",
            judge(worst_rms[shape], high=100 * RMS_TARGET_M),
            worst_rms[shape],
            "Settled short of its places: eq (10)'s 2 cm deadband stops each "
            "subunit once its error along its heading is within 2 cm, and the part "
            "of its error across its heading no subunit can drive out.",
        )
        for shape in SHAPE_NAMES
    ]
    return Findings(
        NAME,
        TITLE,
        ["shape", "trials", "settled", "RMS error cm", "std cm", "time s", "std s"],
        rows,
        claims,
        notes=common.errors(outcomes),
        settings={"subunits": 12, "start": "circle"},
    )


def figures(outcomes: list[Outcome], findings: Findings, out: Path) -> list[str]:
    """Each shape's final loop (first trial) against its desired positions."""
    plt = common.pyplot()
    groups = common.by_condition(outcomes)
    figure, panels = plt.subplots(
        1, len(SHAPE_NAMES), figsize=(3.4 * len(SHAPE_NAMES), 3.4)
    )
    for axes, shape in zip(np.atleast_1d(panels), SHAPE_NAMES, strict=True):
        group = groups.get(shape, [])
        if not group:
            continue
        summary = group[0].summary
        positions = np.array(summary["final_positions_m"])
        desired = np.array(summary["desired_positions_m"])
        axes.plot(
            *np.vstack([positions, positions[:1]]).T,
            "-o",
            color="#4c72b0",
            ms=4,
            label="robot",
        )
        axes.plot(*desired.T, "x", color="#c44e52", ms=7, label="desired")
        axes.set_aspect("equal")
        axes.set_title(f"{shape}: {100 * summary['final_shape_rms_m']:.1f} cm RMS")
        axes.set_xticks([])
        axes.set_yticks([])
    if any(groups.values()):
        np.atleast_1d(panels)[0].legend(fontsize=8)
    return [common.save(figure, out / "shapes.png")]

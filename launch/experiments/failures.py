"""``failures`` (Fig 13): 0, 2, 4 and 6 of 12 subunits failed, from a jammed circle.

The robot is placed as the paper placed it by hand (Fig 13, top): one subunit (subunit
0) faces the target direction α exactly, so every other one heads a whole number of
360°/12 = 30° steps from it (``ScenarioOptions.rotation_deg``, computed from the
arena's start and the default target). The failed sets follow the paper: 2 failed are
the subunits facing toward and away from the target; 4 adds the two facing exactly
across it (cos(θ − α) = 0, so f_active, eq (12), is the same as for 2 by
construction); 6 adds the next two nearest across, one on each side of the travel.
The seeds still vary the trials (everything a seed drives but the rotation). The robot
starts jammed and stays jammed (Algorithm 1 never softens a jammed robot), and tracks
without alignment.
"""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from bcsr.launch.experiments import common
from bcsr.launch.experiments.intervals import (
    NOT_REPRODUCED,
    bootstrap,
    judge,
    ratio_of_means,
)
from bcsr.launch.experiments.report import Findings, judged, mean_std
from bcsr.launch.experiments.trials import Outcome, Trial
from bcsr.world.coordinator import algorithm1
from bcsr.world.scenario import (
    ScenarioOptions,
    build_arena,
    build_simulation,
    build_task,
)

NAME = "failures"
TITLE = "Subunit failures (Fig 13)"
RUNTIMES = ("local", "distributed")

FAILED_COUNTS = (0, 2, 4, 6)
QUICK_FAILED_COUNTS = (0, 6)
BASE = ScenarioOptions(start_jammed=True, jam="auto")
QUICK_MAX_TIME_S = 60.0
"""--quick stops a run after a minute: the unfailed robot arrives in under 45 s."""
F_ACTIVE_TOLERANCE = 0.1
"""v(k)/v(0) within 0.1 of f_active(k) (issue #5)."""
EQUAL_F_ACTIVE = 0.02
"""f_active of 2 and 4 failed counts as equal within this (placed as the paper placed
its robot, the two added face exactly across the target, so the two are equal to float
precision)."""
TIE_DECIMALS = 9
"""Headings' cosines are compared rounded to this many decimals, so that subunits
equally near across (by symmetry, up to rounding) are told apart by their ids alone."""


def placed(seed: int) -> ScenarioOptions:
    """The trial's options at ``seed``, turned so that subunit 0 faces the target.

    The circle's subunit 0 heads along the rotation and its centre is at the arena's
    start, so the rotation is the direction from the start to the target.
    """
    options = replace(BASE, seed=seed)
    start_x, start_y = build_arena(options).start_m
    target_x, target_y = build_task(options).target_m
    alpha = math.atan2(target_y - start_y, target_x - start_x)
    return replace(options, rotation_deg=math.degrees(alpha))


def _headings_from_target(seed: int) -> np.ndarray:
    """Every subunit's initial heading relative to the target direction α."""
    options = placed(seed)
    state = build_simulation(options).state()
    alpha = algorithm1.target_direction_rad(
        state.positions_m, build_task(options).target_m
    )
    return np.asarray(state.headings_rad) - alpha


def failed_sets(seed: int) -> dict[int, tuple[int, ...]]:
    """The failed subunits for 2, 4 and 6 failures of the placed circle."""
    relative = _headings_from_target(seed)
    along, across = np.cos(relative), np.sin(relative)
    front, back = int(np.argmax(along)), int(np.argmin(along))
    chosen = [front, back]
    sets = {0: (), 2: tuple(sorted(chosen))}
    for count in (4, 6):
        for side in (1.0, -1.0):  # one on each side of the travel
            candidates = [
                i
                for i in range(len(relative))
                if i not in chosen and across[i] * side > 0
            ]
            chosen.append(
                min(candidates, key=lambda i: (round(abs(along[i]), TIE_DECIMALS), i))
            )
        sets[count] = tuple(sorted(chosen))
    return sets


def f_active(seed: int, failed: tuple[int, ...]) -> float:
    """f_active, eq (12), of the placed circle with ``failed`` inactive."""
    relative = _headings_from_target(seed)
    active = np.ones(len(relative), dtype=bool)
    active[list(failed)] = False
    return algorithm1.active_driving_fraction(relative, 0.0, active)


def trials(count: int, first_seed: int, quick: bool, runtime: str) -> list[Trial]:
    """Each failure count at each seed (and through processes with --runtime)."""
    result = []
    for seed in common.seeds(count, first_seed):
        sets = failed_sets(seed)
        for k in QUICK_FAILED_COUNTS if quick else FAILED_COUNTS:
            options = replace(placed(seed), failed=sets[k])
            if quick:
                options = replace(options, max_time_s=QUICK_MAX_TIME_S)
            parameters = {"f_active": f_active(seed, sets[k]), "failed": sets[k]}
            result.append(
                Trial(NAME, f"{k} failed", seed, options, parameters=parameters)
            )
            if runtime == "distributed":
                result.append(
                    Trial(
                        NAME,
                        f"{k} failed",
                        seed,
                        options,
                        "distributed",
                        parameters,
                        "distributed",
                    )
                )
    return result


def _figures(groups: dict[str, list[Outcome]]) -> dict[int, tuple[float, float, float]]:
    """Per failure count: mean velocity, its std, and mean f_active."""
    figures = {}
    for condition, group in groups.items():
        k = int(condition.split()[0])
        v_mean, v_std = mean_std(common.figure_values(group, "mean_speed_mps"))
        fa = float(np.mean([o.trial.parameters["f_active"] for o in group]))
        figures[k] = (v_mean, v_std, fa)
    return dict(sorted(figures.items()))


def _per_count(groups: dict[str, list[Outcome]], figure) -> dict[int, list[float]]:
    """Per failure count, ``figure`` of each of its trials."""
    return {
        int(condition.split()[0]): [figure(o) for o in group]
        for condition, group in groups.items()
    }


def _largest_gap(f_active_of: list[float]):
    """The statistic: per resample, the largest |v(k)/v(0) − f_active(k)| over k.

    Its groups are v(0) and then v(k) for each k, in the order of ``f_active_of``.
    """

    def gap(base: np.ndarray, *failed: np.ndarray) -> np.ndarray:
        v0 = base.mean(axis=1)
        if not failed:
            return np.full(len(v0), np.nan)
        return np.max(
            [
                np.abs(v.mean(axis=1) / v0 - f)
                for v, f in zip(failed, f_active_of, strict=True)
            ],
            axis=0,
        )

    return gap


def _gap_between_means(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Per resample, |mean of the first − mean of the second|."""
    return np.abs(first.mean(axis=1) - second.mean(axis=1))


def analyse(outcomes: list[Outcome], quick: bool, runtime: str) -> Findings:
    """Velocity next to f_active; the paper's claims on the chosen runtime."""
    local = _figures(common.by_condition(outcomes, "local"))
    remote = _figures(common.by_condition(outcomes, "distributed"))
    chosen = remote if runtime == "distributed" else local
    v0 = chosen.get(0, (math.nan,))[0]
    columns = ["failed", "f_active", "mean velocity cm/s", "std cm/s", "v / v(0)"]
    if runtime == "distributed":
        columns += ["distributed: mean velocity cm/s", "distributed: v / v(0)"]
    rows = []
    for k, (v, s, fa) in local.items():
        base = local[0][0] if 0 in local else math.nan
        row = [k, fa, 100 * v, 100 * s, common.ratio(v, base)]
        if runtime == "distributed" and k in remote:
            row += [100 * remote[k][0], common.ratio(remote[k][0], v0)]
        rows.append(row)
    judged_groups = common.by_condition(
        outcomes, "distributed" if runtime == "distributed" else "local"
    )
    speeds = _per_count(judged_groups, lambda o: o.summary.get("mean_speed_mps"))
    f_actives = _per_count(judged_groups, lambda o: o.trial.parameters["f_active"])
    ratios = {k: common.ratio(v, v0) for k, (v, _, _) in chosen.items()}
    failed_counts = [k for k in chosen if k > 0]
    gap = bootstrap(
        _largest_gap([chosen[k][2] for k in failed_counts]),
        speeds.get(0, []),
        *[speeds[k] for k in failed_counts],
    )
    six = bootstrap(ratio_of_means, speeds.get(6, []), speeds.get(0, []))
    model_ratios = " / ".join(f"{ratios[k]:.2f}" for k in failed_counts)
    claims = [
        judged(
            "velocity follows f_active",
            "same trend",
            f"|v(k)/v(0) − f_active(k)| ≤ {F_ACTIVE_TOLERANCE} for every k",
            ", ".join(
                f"k={k}: {ratios[k]:.2f} vs {chosen[k][2]:.2f}" for k in failed_counts
            )
            + f"; largest gap {gap.text()}",
            judge(gap, high=F_ACTIVE_TOLERANCE) if failed_counts else NOT_REPRODUCED,
            gap,
            "A jammed loop moves as one rigid body, its speed set by drive against "
            "friction. Placed as in Fig 13, six subunits drive (those within 30° of "
            "the travel, either way: 8.7 N of stall force) and six lift. The jammed "
            "ring stands on its driving whegs, so its stowed subunits keep λ = 0.46 "
            "of their weight (docs/physics.md, Calibration: fitted on the six "
            "failed). Failing the two that face along the travel takes 3.2 N of "
            "drive and adds their stowed bodies' friction (λ × 1.03 N each); the "
            "two added for four failed face across and drive nothing, but add "
            "their friction too, so v(4) sits below v(2) as in the paper. The "
            "closed-form balance of a rigid ring on these numbers is what the model "
            f"measures ({model_ratios}; tests/test_physics.py checks it). Two "
            "failed keep less than f_active's 0.73 because the lifters' friction is "
            "nearly Coulomb at 1-3 cm/s (a slip speed of 5 mm/s): it does not fall "
            "with the speed as a drag would, so losing drive costs more than its "
            "share. Friction is not tuned to this experiment beyond λ's one point.",
        ),
        judged(
            "6 failed: about 40 % slower",
            "v(6) / v(0) ≈ 0.6",
            "v(6) / v(0) in [0.5, 0.7]",
            six.text(),
            judge(six, 0.5, 0.7),
            six,
        ),
    ]
    if 2 in chosen and 4 in chosen:
        equal = bootstrap(_gap_between_means, f_actives[4], f_actives[2])
        claims.insert(
            1,
            judged(
                "f_active is the same for 2 and 4 failed",
                "equal",
                f"|f_active(4) − f_active(2)| ≤ {EQUAL_F_ACTIVE}",
                f"{chosen[2][2]:.3f} and {chosen[4][2]:.3f}; "
                f"difference {equal.text(3)}",
                judge(equal, high=EQUAL_F_ACTIVE),
                equal,
            ),
        )
    sets = {}
    for outcome in outcomes:
        if outcome.trial.runtime == "local":
            failed = outcome.trial.parameters["failed"]
            sets.setdefault(outcome.trial.seed, []).append(
                f"{len(failed)}: {list(failed)}"
            )
    notes = [
        "Placed as the paper's Fig 13 (top): subunit 0 faces the target, the others "
        "30° apart, so the two added for 4 failed face exactly across it."
    ]
    notes += [f"failed sets, seed {seed}: " + "; ".join(s) for seed, s in sets.items()]
    if runtime == "distributed":
        notes.append(
            "Claims are judged on the distributed runs: every agent process started, "
            "the failed ones SIGKILLed at 0 s, the world failing them when their "
            "liveliness token dropped."
        )
    return Findings(
        NAME,
        TITLE,
        columns,
        rows,
        claims,
        notes=notes + common.errors(outcomes),
        settings={
            "subunits": 12,
            "start": "jammed circle, subunit 0 facing the target",
            "runtime": runtime,
        },
    )


def figures(outcomes: list[Outcome], findings: Findings, out: Path) -> list[str]:
    """Normalised velocity next to f_active, and the failed sets of the first seed."""
    plt = common.pyplot()
    local = _figures(common.by_condition(outcomes, "local"))
    counts = list(local)
    v0 = local.get(0, (math.nan,))[0]
    figure, (bars, sketch) = plt.subplots(1, 2, figsize=(10, 4))
    x = np.arange(len(counts))
    bars.bar(
        x - 0.2,
        [local[k][0] / v0 for k in counts],
        0.4,
        yerr=[local[k][1] / v0 for k in counts],
        capsize=4,
        label="v / v(0)",
    )
    bars.bar(x + 0.2, [local[k][2] for k in counts], 0.4, label="f_active (eq 12)")
    bars.set_xticks(x, [f"{k} failed" for k in counts])
    bars.set_ylim(0, 1.15)
    bars.legend()
    bars.set_title("Velocity next to f_active")
    finished = [o for o in outcomes if o.error is None]
    if not finished:
        plt.close(figure)
        return []
    seed = min(o.trial.seed for o in finished)
    state = build_simulation(placed(seed)).state()
    sets = failed_sets(seed)
    for offset, k in enumerate(counts):
        positions = state.positions_m + np.array([offset * 0.9, 0.0])
        failed = np.zeros(len(positions), dtype=bool)
        failed[list(sets[k])] = True
        sketch.scatter(*positions[~failed].T, c="#4c72b0", s=30)
        sketch.scatter(*positions[failed].T, c="k", marker="x", s=50)
        sketch.text(positions[:, 0].mean(), -0.5, f"{k} failed", ha="center")
    sketch.set_aspect("equal")
    sketch.axis("off")
    sketch.set_title(f"Failed subunits (×), seed {seed}; the target is to the right")
    return [common.save(figure, out / "failures.png")]

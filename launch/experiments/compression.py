"""``compression`` (Fig 7): a C-shaped robot between two plates, jammed and unjammed.

The robot forms a C by the shape law, stops, jams (or not), and two plates close on it
at 1 cm/s each; force is read against displacement from first contact, and the
average stiffness is the mean slope over 2 cm intervals, as the paper computes it.
"""

from pathlib import Path

import numpy as np

from bcsr.launch.experiments import common
from bcsr.launch.experiments.intervals import (
    NOT_REPRODUCED,
    bootstrap,
    judge,
    mean,
    ratio_of_means,
)
from bcsr.launch.experiments.procedures import STIFFNESS_INTERVAL_M
from bcsr.launch.experiments.report import NO_DATA, Findings, judged, mean_std
from bcsr.launch.experiments.trials import Outcome, Trial
from bcsr.world.scenario import ScenarioOptions

NAME = "compression"
TITLE = "Compression of a C shape (Fig 7)"
RUNTIMES = ("local",)

JAMMED_OVER_SOFT = 3.0


def trials(count: int, first_seed: int, quick: bool, runtime: str) -> list[Trial]:
    """Jammed and unjammed at each seed.

    --quick changes nothing here but what ``--trials`` says: a trial takes under a
    second, and a C given less time to form is a different C (its unjammed curve can
    then meet the hinges' bending limit, which reads as stiffness).
    """
    return [
        Trial(
            NAME,
            "jammed" if jammed else "unjammed",
            seed,
            ScenarioOptions(arena="plates", shape="c", seed=seed),
            "compression",
            {"jammed": jammed},
        )
        for jammed in (True, False)
        for seed in common.seeds(count, first_seed)
    ]


def _stiffening(outcome: Outcome) -> bool:
    """Whether the curve's slope over its last third exceeds that over its first."""
    d = np.asarray(outcome.series["displacement_m"])
    f = np.asarray(outcome.series["force_n"])
    if len(d) < 6:
        return False
    third = len(d) // 3
    first = (f[third] - f[0]) / max(d[third] - d[0], 1e-9)
    last = (f[-1] - f[-third]) / max(d[-1] - d[-third], 1e-9)
    return bool(last > first)


def _force_at(outcome: Outcome, displacement_m: float) -> float:
    """The plate force once the plates have closed ``displacement_m`` past contact."""
    d = np.asarray(outcome.series.get("displacement_m", []))
    f = np.asarray(outcome.series.get("force_n", []))
    if len(d) == 0 or d[-1] < displacement_m:
        return float("nan")
    return float(np.interp(displacement_m, d, f))


def analyse(outcomes: list[Outcome], quick: bool, runtime: str) -> Findings:
    """Average stiffness of each state, its ratio, and strain stiffening."""
    groups = common.by_condition(outcomes)
    rows, stiffness = [], {}
    for condition in ("jammed", "unjammed"):
        group = groups.get(condition, [])
        k_mean, k_std = mean_std(
            common.figure_values(group, "average_stiffness_n_per_m")
        )
        stiffness[condition] = k_mean
        rows.append(
            [
                condition,
                len(group),
                k_mean,
                k_std,
                common.mean_of(group, "max_force_n"),
                100 * common.mean_of(group, "shape_rms_m"),
            ]
        )
    stiffnesses = {
        condition: common.figure_values(
            groups.get(condition, []), "average_stiffness_n_per_m"
        )
        for condition in ("jammed", "unjammed")
    }
    ratio = bootstrap(ratio_of_means, stiffnesses["jammed"], stiffnesses["unjammed"])
    jammed = groups.get("jammed", [])
    stiffening = sum(_stiffening(o) for o in jammed)
    stiffening_share = bootstrap(mean, [float(_stiffening(o)) for o in jammed])
    first_step_n = mean_std(
        [_force_at(o, STIFFNESS_INTERVAL_M) for o in groups.get("unjammed", [])]
    )[0]
    # Why the model's jammed C misses, if it does (docs/physics.md, Jamming).
    yields = (
        "The ratio's interval is wide because the jammed C yields span by span "
        "when a span's bending moment reaches its clutches' limit (the drops in "
        "its curves), instead of packing along the whole band, and where the "
        "first span yields varies from trial to trial. The unjammed C meets the "
        "plates with its unpowered subunits' floor friction at once: its curve "
        f"rises to about {first_step_n:.1f} N within the first 2 cm (each failed "
        "subunit's stowed body slides at 1.03 N) and then only mildly (passive "
        "jamming, docs/physics.md), where the paper's soft robot gives little force "
        "over the first few centimetres (§V-A)."
    )
    claims = [
        judged(
            "jammed stiffness far above unjammed",
            "jammed ≫ unjammed",
            f"jammed ≥ {JAMMED_OVER_SOFT:.0f}× unjammed",
            ratio.text(),
            judge(ratio, low=JAMMED_OVER_SOFT)
            if stiffness["unjammed"] > 0
            else NOT_REPRODUCED,
            ratio,
            yields,
        ),
        judged(
            "strain-stiffening force–displacement curve",
            "nonlinear, stiffening",
            "jammed: slope over the last third above the first, in most trials",
            f"{stiffening} of {len(jammed)} trials, share {stiffening_share.text()}"
            if jammed
            else NO_DATA,
            judge(stiffening_share, low=0.5, strict=True),
            stiffening_share,
            yields,
        ),
    ]
    return Findings(
        NAME,
        TITLE,
        [
            "state",
            "trials",
            "average stiffness N/m",
            "std N/m",
            "max force N",
            "C shape RMS cm",
        ],
        rows,
        claims,
        notes=common.errors(outcomes),
        settings={"plates": "1 cm/s each", "travel after contact": "20 cm"},
    )


def figures(outcomes: list[Outcome], findings: Findings, out: Path) -> list[str]:
    """Force against displacement, every trial, jammed and unjammed."""
    plt = common.pyplot()
    groups = common.by_condition(outcomes)
    figure, panels = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for axes, condition in zip(panels, ("jammed", "unjammed"), strict=True):
        for outcome in groups.get(condition, []):
            axes.plot(
                100 * np.asarray(outcome.series["displacement_m"]),
                outcome.series["force_n"],
                alpha=0.7,
            )
        axes.set_title(condition)
        axes.set_xlabel("displacement (cm)")
    panels[0].set_ylabel("plate force (N)")
    return [common.save(figure, out / "compression.png")]

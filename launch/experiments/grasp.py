"""``grasp`` (Fig 8): engulf an object on a load cell, jam (or not), pull it away.

The objects are the paper's 0.5 kg cube and cylinder; the load cell's maximum reading
is the pull force.
"""

from pathlib import Path

import numpy as np

from bcsr.agents import paper
from bcsr.launch.experiments import common
from bcsr.launch.experiments.report import Claim, Findings, mean_std
from bcsr.launch.experiments.trials import Outcome, Trial
from bcsr.world.scenario import ScenarioOptions

NAME = "grasp"
TITLE = "Grasp and pull (Fig 8)"
RUNTIMES = ("local",)

OBJECTS = ("cube", "cylinder")
QUICK_TIME_SCALE = 0.5
"""--quick halves the approach and the pull."""
JAMMED_OVER_SOFT = 2.0
GRIP_N = 0.1
"""The least load-cell force that counts as a pull: far above the solver's residue
(1e-14 N with nothing held), far below the 0.76 N a single vibrating subunit drags."""


def _condition(shape: str, jammed: bool) -> str:
    return f"{shape}, {'jammed' if jammed else 'unjammed'}"


def trials(count: int, first_seed: int, quick: bool, runtime: str) -> list[Trial]:
    """Each object, jammed and not, at each seed."""
    scale = QUICK_TIME_SCALE if quick else 1.0
    return [
        Trial(
            NAME,
            _condition(shape, jammed),
            seed,
            ScenarioOptions(arena=shape, seed=seed),
            "grasp",
            {"jammed": jammed, "time_scale": scale},
        )
        for shape in OBJECTS
        for jammed in (True, False)
        for seed in common.seeds(count, first_seed)
    ]


def _forces(outcomes: list[Outcome]) -> dict[str, tuple[float, float, float]]:
    groups = common.by_condition(outcomes)
    result = {}
    for condition, group in groups.items():
        values = common.figure_values(group, "max_pull_force_n")
        result[condition] = (*mean_std(values), max(values, default=float("nan")))
    return result


def analyse(outcomes: list[Outcome], quick: bool, runtime: str) -> Findings:
    """Maximum pull force of each object and state."""
    force = _forces(outcomes)
    rows = [[c, m, s, top] for c, (m, s, top) in force.items()]
    limit_n = 12 * paper.WHEG_TRACTION_N
    nan = (float("nan"),) * 3
    cube_j, cube_s = (
        force.get("cube, jammed", nan)[0],
        force.get("cube, unjammed", nan)[0],
    )
    cyl_j, cyl_s = (
        force.get("cylinder, jammed", nan)[0],
        force.get("cylinder, unjammed", nan)[0],
    )
    no_grip = (
        "The model's membrane cannot conform to a 5 cm object. It is a chain of "
        "rigid 18 cm pieces, 10 cm wide, bending at most 90° at each hinge (§IV), "
        "so its tightest pocket has parallel sides 8 cm apart: the object sits "
        "loose in it, nothing closes behind it, and backing away leaves it where it "
        "is (measured: the pocket's sides stay 19–35 cm apart). The real membrane "
        "is continuous and granule-filled, and wraps the object on its own scale "
        "before jamming locks that wrap."
    )
    largest = max((t for _, _, t in force.values()), default=float("nan"))
    claims = [
        Claim(
            "jammed pull force well above unjammed",
            "jammed ≫ unjammed",
            f"jammed ≥ {JAMMED_OVER_SOFT:.0f}× unjammed, both objects",
            f"cube {cube_j:.2f} vs {cube_s:.2f} N, "
            f"cylinder {cyl_j:.2f} vs {cyl_s:.2f} N",
            cube_j > GRIP_N
            and cyl_j > GRIP_N
            and cube_j >= JAMMED_OVER_SOFT * cube_s
            and cyl_j >= JAMMED_OVER_SOFT * cyl_s,
            no_grip,
        ),
        Claim(
            "cube at least the cylinder",
            "cube ≥ cylinder",
            f"jammed cube ≥ jammed cylinder, and above {GRIP_N} N",
            f"{cube_j:.2f} vs {cyl_j:.2f} N",
            cube_j > GRIP_N and cube_j >= cyl_j,
            no_grip,
        ),
        Claim(
            "limited by traction",
            "≈ 17 N at best",
            f"a pull above {GRIP_N} N, never above N × f_w = {limit_n:.1f} N",
            f"largest {largest:.2f} N",
            GRIP_N < largest <= limit_n,
            no_grip,
        ),
    ]
    return Findings(
        NAME,
        TITLE,
        ["condition", "max pull force N", "std N", "largest N"],
        rows,
        claims,
        notes=common.errors(outcomes),
        settings={"objects": "0.5 kg, 5 cm", "load cell": "500 N/m tether"},
    )


def figures(outcomes: list[Outcome], findings: Findings, out: Path) -> list[str]:
    """Maximum pull force by object and state, and one trial's load-cell reading."""
    plt = common.pyplot()
    force = _forces(outcomes)
    figure, (bars, curve) = plt.subplots(1, 2, figsize=(10, 4))
    x = np.arange(len(OBJECTS))
    for offset, jammed in ((-0.2, True), (0.2, False)):
        values = [
            force.get(_condition(o, jammed), (np.nan, np.nan, np.nan)) for o in OBJECTS
        ]
        bars.bar(
            x + offset,
            [v[0] for v in values],
            0.4,
            yerr=[v[1] for v in values],
            capsize=4,
            label="jammed" if jammed else "unjammed",
        )
    bars.set_xticks(x, OBJECTS)
    bars.set_ylabel("maximum pull force (N)")
    bars.set_ylim(bottom=0.0, top=max(bars.get_ylim()[1], 10 * GRIP_N))
    bars.legend()
    groups = common.by_condition(outcomes)
    for condition, group in groups.items():
        curve.plot(
            group[0].series["time_s"],
            group[0].series["load_cell_force_n"],
            label=condition,
        )
    curve.set_xlabel("time (s)")
    curve.set_ylabel("load cell (N)")
    # At least the grip threshold tall: a flat zero should look flat, not like
    # solver residue blown up to fill the panel.
    curve.set_ylim(bottom=0.0, top=max(curve.get_ylim()[1], 10 * GRIP_N))
    if groups:
        curve.legend(fontsize=8)
    return [common.save(figure, out / "grasp.png")]

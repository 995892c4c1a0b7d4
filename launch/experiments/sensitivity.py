"""``bcsr sensitivity``: every experiment again, each fitted or numerical value moved.

The sweep runs every experiment as ``bcsr experiment all`` does (the same
``run_experiment``, in this process's runtime, locally) once with the frozen parameters
(``baseline``) and once per variant: each fitted parameter of
``calibration.CALIBRATION_POINTS`` at ×0.75 and ×1.25, and each numerical setting of
``NUMERICAL_SETTINGS`` at half and double. A claim that counts as reproduced in the
baseline and not in a variant, or the other way round, flips there.

A validation claim that flips under a numerical setting rests on the numerics, not the
physics: the results page shows it indeterminate. A flip under a fitted parameter's
±25 % says how much the claim leans on the fit, and is listed, not demoted.

Layout: ``DIR/sweep.json`` (the settings and the variants), then
``DIR/<variant>/<experiment>/`` as ``bcsr experiment`` writes it, with a
``status.json`` once that experiment is done (complete, or refused by the options'
checks). A rerun skips what is done with the same values, so Ctrl-C or a crash loses
at most the experiment that was running.
"""

import dataclasses
import json
import math
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bcsr.launch.experiments import EXPERIMENTS, calibration
from bcsr.launch.experiments.report import (
    Claim,
    Findings,
    json_ready,
    markdown_table,
    read,
)
from bcsr.launch.experiments.run import PlanError, run_experiment
from bcsr.world.physics.parameters import RobotParameters, SimulationParameters

BASELINE = "baseline"
FITTED = "fitted"
NUMERICAL = "numerical"
FITTED_FACTORS = (0.75, 1.25)
"""A fitted parameter ±25 %: about the spread a fit on five trials leaves."""
NUMERICAL_FACTORS = (0.5, 2.0)
"""A numerical setting halved and doubled: a result that rests on the physics stays."""
NUMERICAL_SETTINGS = (
    "collision_slop_m",
    "physics_substeps",
    "solver_iterations",
    "membrane_link_armature_kgm2",
)
"""The settings chosen for the solver, not the physics (docs/physics.md): three of
``SimulationParameters`` and the membrane links' armature, a ``RobotParameters``
field."""
SWEEP_FILE = "sweep.json"
STATUS_FILE = "status.json"


class SweepError(ValueError):
    """The sweep cannot run or be read as asked; nothing has run."""


@dataclass(frozen=True)
class Variant:
    """One run of every experiment: the frozen set with at most one value moved."""

    name: str
    """Its folder: ``baseline`` or ``<parameter>-x<factor>``."""
    kind: str
    """``baseline``, ``fitted`` or ``numerical``."""
    parameter: str = ""
    factor: float = 1.0
    value: float = math.nan
    """The moved value (whole for a whole-numbered setting)."""
    frozen: float = math.nan
    """The parameter's value in the frozen set."""
    robot_params: dict[str, float] = field(default_factory=dict)
    simulation_params: dict[str, float] = field(default_factory=dict)

    @property
    def label(self) -> str:
        """``solver_iterations × 0.5``; ``baseline`` for the frozen set."""
        if self.kind == BASELINE:
            return BASELINE
        return f"{self.parameter} × {self.factor:g}"


def _frozen_value(parameter: str) -> tuple[float, bool, bool]:
    """The parameter's frozen value, whether it is a robot one, and whether whole."""
    for kind, robot in ((RobotParameters, True), (SimulationParameters, False)):
        found = {f.name: f for f in dataclasses.fields(kind)}
        if parameter in found:
            return (
                float(getattr(kind(), parameter)),
                robot,
                found[parameter].type is int,
            )
    raise SweepError(f"{parameter} is neither a robot nor a simulation parameter")


def _variant(parameter: str, factor: float, kind: str) -> Variant:
    frozen, robot, whole = _frozen_value(parameter)
    value = frozen * factor
    if whole:  # half of 25 iterations is 13: rounded half up, and never below 1
        value = float(max(1, math.floor(value + 0.5)))
    moved = {parameter: value}
    return Variant(
        f"{parameter}-x{factor:g}",
        kind,
        parameter,
        factor,
        value,
        frozen,
        moved if robot else {},
        {} if robot else moved,
    )


def variants() -> list[Variant]:
    """The baseline, then each fitted parameter's, then each numerical setting's."""
    fitted = dict.fromkeys(p.parameter for p in calibration.CALIBRATION_POINTS)
    return [
        Variant(BASELINE, BASELINE),
        *[_variant(p, f, FITTED) for p in fitted for f in FITTED_FACTORS],
        *[
            _variant(p, f, NUMERICAL)
            for p in NUMERICAL_SETTINGS
            for f in NUMERICAL_FACTORS
        ],
    ]


def _say(line: str) -> None:
    print(f"bcsr sensitivity: {line}", file=sys.stderr, flush=True)


def run_sweep(
    out: Path,
    trials: int,
    seed: int,
    quick: bool,
    workers: int | None = None,
    names: Iterable[str] = EXPERIMENTS,
    run: Callable[..., tuple[Findings, bool]] = run_experiment,
    say: Callable[[str], None] = _say,
) -> tuple[bool, int]:
    """Run the sweep into ``out``; whether Ctrl-C cut it short, and trials failed.

    ``run`` is ``run_experiment`` (a test gives its own). SweepError if ``out`` holds
    a sweep of other settings (its runs would not compare).
    """
    settings = {"trials": trials, "first seed": seed, "quick": quick}
    planned = variants()
    sweep_path = out / SWEEP_FILE
    if sweep_path.exists():
        try:
            before = json.loads(sweep_path.read_text())["settings"]
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise SweepError(f"{sweep_path} is not a sweep's: {error}") from None
        if before != settings:
            raise SweepError(
                f"{out} holds a sweep with {_settings_text(before)}, not "
                f"{_settings_text(settings)}: rerun with those, or use another --out"
            )
    out.mkdir(parents=True, exist_ok=True)
    names = list(names)
    record = {
        "settings": settings,
        "experiments": names,
        "variants": [dataclasses.asdict(v) for v in planned],
    }
    text = json.dumps(json_ready(record), indent=2, allow_nan=False)
    sweep_path.write_text(text + "\n")
    say(
        f"{len(planned)} runs of every experiment into {out}: "
        + ", ".join(v.label for v in planned)
    )
    failed = 0
    for number, variant in enumerate(planned, 1):
        for name in names:
            folder = out / variant.name / name
            where = f"variant {number} of {len(planned)}, {variant.label}: {name}"
            if _done(folder, variant):
                say(f"{where}: done before, skipped")
                continue
            say(where)
            try:
                findings, interrupted = run(
                    name,
                    trials,
                    seed,
                    quick,
                    folder,
                    "local",
                    workers,
                    robot_params=variant.robot_params,
                    simulation_params=variant.simulation_params,
                )
            except PlanError as error:
                reason = str(error).removeprefix(f"experiment {name}: ")
                say(f"{where}: refused: {reason}")
                _write_status(folder, variant, refused=reason)
                continue
            if interrupted:
                return True, failed
            failed += findings.failed_trials
            _write_status(folder, variant)
    return False, failed


def _settings_text(settings: dict[str, Any]) -> str:
    flags = f"--trials {settings.get('trials')}"
    if settings.get("first seed"):
        flags += f" --seed {settings['first seed']}"
    return flags + (" --quick" if settings.get("quick") else "")


def _identity(variant: Variant) -> dict[str, Any]:
    """What a done experiment must have run with to count as this variant's."""
    return {
        "robot_params": variant.robot_params,
        "simulation_params": variant.simulation_params,
    }


def _done(folder: Path, variant: Variant) -> bool:
    try:
        status = json.loads((folder / STATUS_FILE).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(status, dict) and status.get("variant") == _identity(variant)


def _write_status(folder: Path, variant: Variant, refused: str = "") -> None:
    folder.mkdir(parents=True, exist_ok=True)
    status = {"variant": _identity(variant), "refused": refused}
    (folder / STATUS_FILE).write_text(json.dumps(status, indent=2) + "\n")


@dataclass
class VariantRun:
    """What one variant's experiments found, as read back."""

    variant: Variant
    findings: dict[str, Findings]
    refused: dict[str, str]
    """Experiments the options' checks refused for this variant, and why."""
    missing: list[str]
    """Experiments not done (not run yet, cut short, or unreadable)."""


@dataclass
class Sweep:
    """A sweep as read back from its folder."""

    settings: dict[str, Any]
    runs: list[VariantRun]

    @property
    def baseline(self) -> VariantRun:
        """The frozen set's run (the first)."""
        return self.runs[0]


def read_sweep(folder: Path) -> Sweep:
    """The sweep in ``folder``; SweepError if it is not one."""
    try:
        record = json.loads((folder / SWEEP_FILE).read_text())
        settings = record["settings"]
        names = [name for name in record["experiments"] if name in EXPERIMENTS]
        planned = [
            Variant(
                **{**v, "value": _number(v["value"]), "frozen": _number(v["frozen"])}
            )
            for v in record["variants"]
        ]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise SweepError(
            f"{folder} is not a sensitivity sweep ({type(error).__name__}: {error}): "
            f"run 'bcsr sensitivity --out {folder}' first"
        ) from None
    if not planned or planned[0].kind != BASELINE:
        raise SweepError(f"{folder / SWEEP_FILE} has no baseline run")
    runs = []
    for variant in planned:
        run = VariantRun(variant, {}, {}, [])
        for name in names:
            experiment = folder / variant.name / name
            try:
                status = json.loads((experiment / STATUS_FILE).read_text())
                if status.get("refused"):
                    run.refused[name] = status["refused"]
                else:
                    run.findings[name] = read(experiment / "results.json")
                    run.findings[name].experiment = name
            except (OSError, ValueError, AttributeError):
                run.missing.append(name)
        runs.append(run)
    return Sweep(settings, runs)


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def flips(baseline: VariantRun, run: VariantRun) -> list[tuple[str, Claim, Claim]]:
    """Each claim that counts as reproduced in one run and not the other.

    As (experiment, the baseline's claim, the variant's), for the claims both state.
    """
    found = []
    for name, findings in run.findings.items():
        if name not in baseline.findings:
            continue
        before = {c.claim: c for c in baseline.findings[name].claims}
        for claim in findings.claims:
            was = before.get(claim.claim)
            if was is not None and was.reproduced != claim.reproduced:
                found.append((name, was, claim))
    return found


def fragile(sweep: Sweep) -> dict[tuple[str, str], list[str]]:
    """Validation claims that flip under a numerical setting, and the variants."""
    result: dict[tuple[str, str], list[str]] = {}
    for run in sweep.runs:
        if run.variant.kind != NUMERICAL:
            continue
        for name, before, _ in flips(sweep.baseline, run):
            if not calibration.is_calibration(name, before.claim):
                result.setdefault((name, before.claim), []).append(run.variant.label)
    return result


def page_section(sweep: Sweep) -> list[str]:
    """The results page's Sensitivity section: each variant and its flips."""
    rows = []
    for run in sweep.runs:
        variant = run.variant
        if variant.kind == BASELINE:
            counted = sum(f.reproduced for f in run.findings.values())
            total = sum(len(f.claims) for f in run.findings.values())
            rows.append(
                [BASELINE, "–", "the frozen set", f"{counted} of {total} reproduced"]
                + [_gaps(run)]
            )
            continue
        changes = [
            f"{name}: {before.claim} ({before.mark} → {after.mark})"
            for name, before, after in flips(sweep.baseline, run)
        ]
        rows.append(
            [
                variant.label,
                variant.kind,
                f"{variant.value:.4g} (frozen {variant.frozen:.4g})",
                "; ".join(changes) or "none",
                _gaps(run),
            ]
        )
    settings = sweep.settings
    return [
        "## Sensitivity",
        "",
        "`bcsr sensitivity` ran every experiment "
        f"({_settings_text(settings)}) with the frozen parameters and once per "
        "variant: each fitted parameter at ×0.75 and ×1.25, each numerical setting "
        "(the solver's, not the physics') at half and double. A flip is a claim that "
        "counts as reproduced in the baseline run and not in the variant's, or the "
        "other way round. A validation claim that flips under a numerical setting "
        "is shown indeterminate above and not counted: it rests on the numerics. A "
        "flip under a fitted parameter's ±25 % is listed, not demoted.",
        "",
        markdown_table(
            ["variant", "kind", "value", "claims that flip", "not compared"], rows
        ),
        "",
    ]


def _gaps(run: VariantRun) -> str:
    """What a run leaves out: refused and not (yet) run experiments."""
    reasons: dict[str, list[str]] = {}
    for name, why in run.refused.items():
        reasons.setdefault(why, []).append(name)
    parts = [f"refused ({', '.join(names)}): {why}" for why, names in reasons.items()]
    if run.missing:
        parts.append("not run: " + ", ".join(run.missing))
    return "; ".join(parts) or "–"

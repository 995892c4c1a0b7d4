"""The results page's calibration, validation and sensitivity sections, and the sweep.

On fabricated findings and a stand-in for ``run_experiment``: nothing is simulated, so
each test takes well under a second.
"""

import json
from types import SimpleNamespace

import pytest

from bcsr.launch import cli
from bcsr.launch.experiments import calibration, sensitivity
from bcsr.launch.experiments.intervals import (
    INDETERMINATE,
    NOT_REPRODUCED,
    REPRODUCED,
    Estimate,
)
from bcsr.launch.experiments.report import Findings, judged, write
from bcsr.launch.experiments.results_page import write_results_page
from bcsr.launch.experiments.run import PlanError

FITTED_CLAIM = ("tracking", "jamming adds about 20 %")
POINT = SimpleNamespace(
    parameter="wheg_traction_n",
    value=1.6,
    plausible=(1.2, 2.0),
    plausible_why="a silicone wheg on paper",
    experiment=FITTED_CLAIM[0],
    claim=FITTED_CLAIM[1],
    paper="§V-D: 20 % faster jammed",
    target=1.2,
)
NAMES = ("tracking", "failures")


@pytest.fixture(autouse=True)
def no_rejected_mechanisms(monkeypatch):
    monkeypatch.setattr(calibration, "REJECTED_MECHANISMS", (), raising=False)


@pytest.fixture
def one_point(monkeypatch):
    monkeypatch.setattr(calibration, "CALIBRATION_POINTS", (POINT,))


def _claim(text: str, status: str) -> object:
    value = {REPRODUCED: 1.3, INDETERMINATE: 1.2, NOT_REPRODUCED: 1.0}[status]
    estimate = Estimate(value, value - 0.05, value + 0.05)
    return judged(text, "paper", "≥ 1.2", estimate.text(), status, estimate, "why")


def _findings(name: str, statuses: dict[str, str]) -> Findings:
    claims = [_claim(text, status) for text, status in statuses.items()]
    return Findings(name, name, ["condition"], [["a"]], claims)


BASELINE = {
    "tracking": {
        "alignment raises mean velocity": REPRODUCED,
        "jamming adds about 20 %": REPRODUCED,
        "NA oscillates without alignment, settles with it": INDETERMINATE,
    },
    "failures": {"6 failed: about 40 % slower": NOT_REPRODUCED},
}


def _write_experiments(folder, statuses=BASELINE) -> None:
    for name, claims in statuses.items():
        write(_findings(name, claims), folder / name)


def test_the_page_opens_with_calibration_apart_from_validation(
    one_point, tmp_path
) -> None:
    _write_experiments(tmp_path / "experiments")
    page, dropped = write_results_page(tmp_path / "experiments", tmp_path / "r.md")
    text = page.read_text()
    assert dropped == []
    assert (
        "**2 of 4 claims reproduced** (1 calibration point, hit by construction; "
        "1 of 3 validation claims predicted; 1 indeterminate)."
    ) in text
    assert "no parameter was changed" not in text
    assert "`docs/physics.md` (Calibration)" in text
    calibration_part = text.split("## Calibration")[1].split("## Validation")[0]
    validation_part = text.split("## Validation")[1].split("\n## ")[0]
    assert (
        "| Target tracking (Fig 10) | jamming adds about 20 % | §V-D: 20 % faster "
        "jammed | `wheg_traction_n` | 1.6 | [1.2, 2]: a silicone wheg on paper | "
        "1.30 [1.25, 1.35] | ✓ |"
    ) in calibration_part
    assert "jamming adds" not in validation_part
    assert "| alignment raises mean velocity | paper | 1.30 [1.25, 1.35] | ✓ |" in (
        validation_part
    )
    assert "| NA oscillates without alignment, settles with it | paper | 1.20 " in (
        validation_part
    )
    assert "1.20 [1.15, 1.25] | ≈ |" in validation_part
    assert "| 1.00 [0.95, 1.05] | ✗ |" in validation_part
    assert "## Rejected mechanisms" not in text


def test_without_calibration_points_every_claim_is_validation(
    monkeypatch, tmp_path
) -> None:
    monkeypatch.setattr(calibration, "CALIBRATION_POINTS", ())
    _write_experiments(tmp_path / "experiments")
    text = write_results_page(tmp_path / "experiments", tmp_path / "r.md")[0]
    assert "(0 calibration points, hit by construction; 2 of 4 validation" in (
        text.read_text()
    )


def test_a_point_naming_a_claim_no_experiment_states_is_said(
    monkeypatch, tmp_path
) -> None:
    renamed = SimpleNamespace(**{**vars(POINT), "claim": "jamming adds 20 %"})
    monkeypatch.setattr(calibration, "CALIBRATION_POINTS", (renamed,))
    _write_experiments(tmp_path / "experiments")
    _, dropped = write_results_page(tmp_path / "experiments", tmp_path / "r.md")
    assert dropped == [
        "calibration point wheg_traction_n: tracking states no claim "
        "'jamming adds 20 %'"
    ]


def test_rejected_mechanisms_are_listed(one_point, monkeypatch, tmp_path) -> None:
    rejected = SimpleNamespace(
        mechanism="wheg slip", fitted_on="Fig 13", value="3.1 N", rejected_by="Fig 8"
    )
    monkeypatch.setattr(calibration, "REJECTED_MECHANISMS", (rejected,), raising=False)
    _write_experiments(tmp_path / "experiments")
    text = write_results_page(tmp_path / "experiments", tmp_path / "r.md")[0]
    assert "## Rejected mechanisms" in text.read_text()
    assert "| wheg slip | Fig 13 | 3.1 N | Fig 8 |" in text.read_text()


class FakeRun:
    """Stands in for run_experiment: writes findings whose claims a variant sets."""

    def __init__(
        self,
        changes: dict[str, dict[str, dict[str, str]]] | None = None,
        interrupt_at: int | None = None,
        refuse: str = "",
    ) -> None:
        self.changes = changes or {}
        self.interrupt_at = interrupt_at
        self.refuse = refuse
        self.calls: list[tuple[str, str]] = []

    def __call__(self, name, trials, seed, quick, folder, runtime, workers,
                 robot_params, simulation_params):  # fmt: skip
        variant = folder.parent.name
        self.calls.append((variant, name))
        if variant == self.refuse:
            raise PlanError(f"experiment {name}: physics step too long")
        statuses = {**BASELINE[name], **self.changes.get(variant, {}).get(name, {})}
        findings = _findings(name, statuses)
        write(findings, folder)
        interrupted = len(self.calls) == self.interrupt_at
        return findings, interrupted


FLIPS = {
    # A validation claim flips under a numerical setting: shown indeterminate.
    "solver_iterations-x0.5": {
        "tracking": {"alignment raises mean velocity": NOT_REPRODUCED}
    },
    # The calibration point flips under one: listed, never demoted.
    "collision_slop_m-x2": {"tracking": {"jamming adds about 20 %": NOT_REPRODUCED}},
    # A validation claim flips under a fitted parameter's 25 %: listed only.
    "wheg_traction_n-x1.25": {"failures": {"6 failed: about 40 % slower": REPRODUCED}},
    # Reproduced to indeterminate counts as a flip; indeterminate to not does not.
    "physics_substeps-x2": {
        "tracking": {
            "alignment raises mean velocity": INDETERMINATE,
            "NA oscillates without alignment, settles with it": NOT_REPRODUCED,
        }
    },
}


def _sweep(tmp_path, run: FakeRun) -> tuple[bool, int]:
    return sensitivity.run_sweep(
        tmp_path / "sweep", 2, 0, True, names=NAMES, run=run, say=lambda line: None
    )


def test_the_variants_are_the_fitted_and_the_numerical_ones(one_point) -> None:
    planned = {v.name: v for v in sensitivity.variants()}
    assert list(planned)[0] == "baseline"
    assert planned["wheg_traction_n-x0.75"].robot_params == {
        "wheg_traction_n": pytest.approx(1.2)
    }
    assert planned["wheg_traction_n-x0.75"].kind == "fitted"
    half = planned["solver_iterations-x0.5"]
    assert half.kind == "numerical" and half.simulation_params == {
        "solver_iterations": 13.0  # half of 25, rounded half up: a whole number
    }
    assert planned["membrane_link_armature_kgm2-x2"].robot_params == {
        "membrane_link_armature_kgm2": pytest.approx(2 * frozen_armature())
    }
    assert len(planned) == 1 + 2 + 2 * len(sensitivity.NUMERICAL_SETTINGS)


def frozen_armature() -> float:
    from bcsr.world.physics.parameters import RobotParameters

    return RobotParameters().membrane_link_armature_kgm2


def test_flips_are_found_and_numerical_ones_demote_validation(
    one_point, tmp_path
) -> None:
    run = FakeRun(FLIPS)
    assert _sweep(tmp_path, run) == (False, 0)
    sweep = sensitivity.read_sweep(tmp_path / "sweep")
    by_name = {r.variant.name: r for r in sweep.runs}
    flipped = {
        name: [(e, b.claim, b.mark, a.mark) for e, b, a in
               sensitivity.flips(sweep.baseline, by_name[name])]
        for name in by_name
    }  # fmt: skip
    assert flipped["solver_iterations-x0.5"] == [
        ("tracking", "alignment raises mean velocity", "✓", "✗")
    ]
    assert flipped["physics_substeps-x2"] == [
        ("tracking", "alignment raises mean velocity", "✓", "≈")
    ]
    assert flipped["wheg_traction_n-x1.25"] == [
        ("failures", "6 failed: about 40 % slower", "✗", "✓")
    ]
    assert flipped["wheg_traction_n-x0.75"] == [] == flipped["baseline"]
    assert sensitivity.fragile(sweep) == {
        ("tracking", "alignment raises mean velocity"): [
            "physics_substeps × 2",
            "solver_iterations × 0.5",
        ]
    }
    _write_experiments(tmp_path / "experiments")
    page, _ = write_results_page(
        tmp_path / "experiments", tmp_path / "r.md", tmp_path / "sweep"
    )
    text = page.read_text()
    # The demoted claim no longer counts: 1 of 4, with 2 indeterminate.
    assert (
        "**1 of 4 claims reproduced** (1 calibration point, hit by construction; "
        "0 of 3 validation claims predicted; 2 indeterminate)"
    ) in text
    validation_part = text.split("## Validation")[1].split("\n## ")[0]
    assert (
        "| alignment raises mean velocity | paper | 1.30 [1.25, 1.35] | ≈ flips under "
        "physics_substeps × 2, solver_iterations × 0.5 |"
    ) in validation_part
    assert "| 6 failed: about 40 % slower | paper | 1.00 [0.95, 1.05] | ✗ |" in (
        validation_part
    )  # flipped under a fitted parameter only: not demoted
    assert (
        "**Indeterminate: alignment raises mean velocity.** It flips under "
        "physics_substeps × 2, solver_iterations × 0.5 (Sensitivity)"
    ) in text
    section = text.split("## Sensitivity")[1].split("\n## ")[0]
    assert (
        "| solver_iterations × 0.5 | numerical | 13 (frozen 25) | tracking: "
        "alignment raises mean velocity (✓ → ✗) | – |"
    ) in section
    assert (
        "| collision_slop_m × 2 | numerical | 0.002 (frozen 0.001) | tracking: "
        "jamming adds about 20 % (✓ → ✗) | – |"
    ) in section
    assert "| wheg_traction_n × 0.75 | fitted | 1.2 (frozen 1.6) | none | – |" in (
        section
    )
    # The calibration point flipped under a numerical setting and still counts.
    assert "1.30 [1.25, 1.35] | ✓ |" in text.split("## Calibration")[1]


def test_a_rerun_skips_what_is_done_and_goes_on_after_an_interruption(
    one_point, tmp_path
) -> None:
    first = FakeRun(interrupt_at=5)
    assert _sweep(tmp_path, first) == (True, 0)
    assert len(first.calls) == 5
    second = FakeRun()
    assert _sweep(tmp_path, second) == (False, 0)
    # The interrupted experiment runs again, the four done before do not.
    assert second.calls[0] == first.calls[-1]
    assert not set(first.calls[:-1]) & set(second.calls)
    assert len(first.calls) - 1 + len(second.calls) == 2 * len(sensitivity.variants())
    third = FakeRun()
    assert _sweep(tmp_path, third) == (False, 0) and third.calls == []
    for variant in sensitivity.variants():
        for name in NAMES:
            assert (tmp_path / "sweep" / variant.name / name / "results.json").exists()


def test_a_rerun_with_other_settings_is_refused(one_point, tmp_path) -> None:
    _sweep(tmp_path, FakeRun())
    with pytest.raises(sensitivity.SweepError, match="--trials 2 --quick, not"):
        sensitivity.run_sweep(tmp_path / "sweep", 5, 0, True, names=NAMES,
                              run=FakeRun(), say=lambda line: None)  # fmt: skip


def test_a_refitted_value_runs_again(one_point, monkeypatch, tmp_path) -> None:
    _sweep(tmp_path, FakeRun())
    frozen = sensitivity._frozen_value

    def refitted(parameter: str) -> tuple[float, bool, bool]:
        value, robot, whole = frozen(parameter)
        return (1.5 if parameter == "wheg_traction_n" else value), robot, whole

    monkeypatch.setattr(sensitivity, "_frozen_value", refitted)
    again = FakeRun()
    _sweep(tmp_path, again)
    # Same folders, other values: those run again; the rest (the baseline too,
    # which moves nothing) are done.
    assert {variant for variant, _ in again.calls} == {
        "wheg_traction_n-x0.75",
        "wheg_traction_n-x1.25",
    }


def test_a_refused_variant_is_recorded_and_shown(one_point, tmp_path) -> None:
    _sweep(tmp_path, FakeRun(refuse="physics_substeps-x0.5"))
    sweep = sensitivity.read_sweep(tmp_path / "sweep")
    refused = next(r for r in sweep.runs if r.variant.name == "physics_substeps-x0.5")
    assert set(refused.refused) == set(NAMES) and refused.findings == {}
    again = FakeRun(refuse="physics_substeps-x0.5")
    _sweep(tmp_path, again)
    assert again.calls == []  # refused once is refused: not tried again
    _write_experiments(tmp_path / "experiments")
    text = write_results_page(
        tmp_path / "experiments", tmp_path / "r.md", tmp_path / "sweep"
    )[0].read_text()
    assert "refused (tracking, failures): physics step too long" in text


def test_a_folder_that_is_no_sweep_is_refused(tmp_path) -> None:
    with pytest.raises(sensitivity.SweepError, match="not a sensitivity sweep"):
        sensitivity.read_sweep(tmp_path)


def _exit_status(argv: list[str], capsys) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exited:
        cli.main(argv)
    return exited.value.code, capsys.readouterr().err


def test_bad_sensitivity_and_parameter_input_exits_2(tmp_path, capsys) -> None:
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("solver_iteration = 10\n")
    fractional = tmp_path / "fractional.json"
    fractional.write_text('{"physics_substeps": 2.5}')
    valid = tmp_path / "valid.json"
    valid.write_text('{"solver_iterations": 30}')
    other = tmp_path / "other"
    other.mkdir()
    (other / "sweep.json").write_text(
        json.dumps({"settings": {"trials": 5, "first seed": 0, "quick": False}})
    )
    for argv, message in (
        (["sensitivity", "--trials", "0"], "--trials"),
        (["sensitivity", "--workers", "0"], "--workers"),
        (["sensitivity", "--out", str(a_file)], "is a file"),
        (["sensitivity", "--out", str(other), "--quick"], "holds a sweep with"),
        (["results", "--from", str(tmp_path), "--sensitivity", str(tmp_path)],
         "not a sensitivity sweep"),
        (["experiment", "shapes", "--simulation-params", str(unknown)],
         "unknown simulation parameter solver_iteration; known: physics_substeps"),
        (["experiment", "shapes", "--simulation-params", str(fractional)],
         "physics_substeps must be a whole number"),
        (["experiment", "shapes", "--robot-params", str(tmp_path / "none.json")],
         "cannot read"),
        (["experiment", "failures", "--runtime", "distributed",
          "--simulation-params", str(valid)], "--simulation-params runs locally"),
    ):  # fmt: skip
        status, stderr = _exit_status(argv, capsys)
        assert status == 2 and message in stderr, (argv, stderr)

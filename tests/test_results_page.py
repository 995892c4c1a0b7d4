"""The results page's calibration and validation sections.

On fabricated findings: nothing is simulated, so each test takes well under a second.
"""

from types import SimpleNamespace

import pytest

from bcsr.launch.experiments import calibration
from bcsr.launch.experiments.intervals import (
    INDETERMINATE,
    NOT_REPRODUCED,
    REPRODUCED,
    Estimate,
)
from bcsr.launch.experiments.report import Findings, judged, write
from bcsr.launch.experiments.results_page import write_results_page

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

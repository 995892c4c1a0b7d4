"""An experiment's findings and the files they are written to.

Its table, the paper's claims against what we measured, as Markdown and JSON.
"""

import dataclasses
import json
import math
from dataclasses import MISSING, asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

NO_DATA = "no data"
"""A claim's measured value when no trial that it needs finished."""


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims, our target for it, and what we measured."""

    claim: str
    paper: str
    target: str
    measured: str
    reproduced: bool
    why_not: str = ""
    """Where it is not reproduced: the physical effect the model lacks."""

    @property
    def has_data(self) -> bool:
        """Whether anything was measured (a reason for a miss needs a miss)."""
        return any(character.isdigit() for character in self.measured)


@dataclass
class Findings:
    """What an experiment found: a table of conditions and the claims."""

    experiment: str
    title: str
    columns: list[str]
    rows: list[list[Any]]
    claims: list[Claim]
    figures: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)
    failed_trials: int = 0
    """Trials that raised instead of finishing (their errors are in ``notes``)."""

    @property
    def reproduced(self) -> int:
        """How many claims hold."""
        return sum(claim.reproduced for claim in self.claims)


def mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and (population) standard deviation, NaN for no values."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return math.nan, math.nan
    return float(np.mean(finite)), float(np.std(finite))


def cell(value: Any) -> str:
    """A table cell: numbers to three significant figures."""
    if value is None:  # NaN, as JSON keeps it
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        return f"{value:.3g}"
    return str(value).replace("|", "\\|")  # a bare | would end the cell


def markdown_table(columns: list[str], rows: list[list[Any]]) -> str:
    """A GitHub Markdown table."""
    lines = [
        "| " + " | ".join(columns) + " |",
        "| " + " | ".join("---" for _ in columns) + " |",
    ]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def claims_table(claims: list[Claim]) -> str:
    """The claims as a Markdown table, one row each."""
    return markdown_table(
        ["paper's claim", "paper", "target", "measured", "reproduced"],
        [
            [
                c.claim,
                c.paper,
                c.target,
                c.measured,
                "✓" if c.reproduced else ("✗" if c.has_data else "–"),
            ]
            for c in claims
        ],
    )


def markdown(findings: Findings, figure_prefix: str = "") -> str:
    """The experiment's page section: settings, table, figures, claims and notes."""
    parts = [f"## {findings.title}", ""]
    if findings.settings:
        parts += [
            ", ".join(f"{key} {value}" for key, value in findings.settings.items()),
            "",
        ]
    parts += [markdown_table(findings.columns, findings.rows), ""]
    for figure in findings.figures:
        parts += [f"![{findings.experiment}]({figure_prefix}{figure})", ""]
    parts += [claims_table(findings.claims), ""]
    for claim in findings.claims:
        if not claim.reproduced and claim.why_not and claim.has_data:
            parts += [f"- **Not reproduced: {claim.claim}.** {claim.why_not}"]
    for note in findings.notes:
        parts += [f"- {note}"]
    return "\n".join(parts).rstrip() + "\n"


def write(findings: Findings, out: Path) -> None:
    """``results.md`` and ``results.json`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.md").write_text(markdown(findings))
    data = json_ready(asdict(findings))
    text = json.dumps(data, indent=2, allow_nan=False)  # NaN is not JSON: null
    (out / "results.json").write_text(text + "\n")


def json_ready(value: Any) -> Any:
    """``value`` with numpy scalars as Python numbers and NaN or ±inf as None."""
    if isinstance(value, dict):
        return {key: json_ready(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(item) for item in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, str | int | float | bool):
        return value
    return str(value)


def read(path: Path) -> Findings:
    """Findings back from a ``results.json``; ValueError naming it if it is not one."""
    try:
        data = json.loads(path.read_text())
        problem = _shape_problem(data)
        if problem is None:
            data["claims"] = [Claim(**claim) for claim in data["claims"]]
            return Findings(**data)
    except (OSError, UnicodeDecodeError, ValueError, TypeError) as error:
        problem = f"{type(error).__name__}: {error}"
    raise ValueError(f"{path} is not an experiment's results.json ({problem})")


_CLAIM_TYPES = {
    "claim": str,
    "paper": str,
    "target": str,
    "measured": str,
    "reproduced": bool,
    "why_not": str,
}
_FINDINGS_TYPES = {
    "experiment": str,
    "title": str,
    "columns": list,
    "rows": list,
    "claims": list,
    "figures": list,
    "notes": list,
    "settings": dict,
    "failed_trials": int,
}


def _shape_problem(data: Any) -> str | None:
    """What is wrong with ``data`` as written by ``write``, None if nothing."""
    if not isinstance(data, dict):
        return f"expected an object, got {type(data).__name__}"
    for key, kind in _FINDINGS_TYPES.items():
        if key in data and not isinstance(data[key], kind):
            return f"{key} must be a {kind.__name__}"
    fields = dataclasses.fields(Findings)
    required = {f.name for f in fields if f.default is f.default_factory is MISSING}
    missing = required - set(data)
    unknown = set(data) - {f.name for f in fields}
    if missing or unknown:
        return f"missing {sorted(missing)}, unknown {sorted(unknown)}"
    if not all(isinstance(row, list) for row in data["rows"]):
        return "every row must be a list"
    if not all(
        isinstance(text, str) for text in data["columns"] + data.get("notes", [])
    ):
        return "columns and notes must be text"
    for figure in data.get("figures", []):
        if not isinstance(figure, str) or Path(figure).name != figure:
            return f"a figure must be a file name beside it, got {figure!r}"
    for claim in data["claims"]:
        if not isinstance(claim, dict) or set(claim) - set(_CLAIM_TYPES):
            return "every claim must be an object of a claim's fields"
        for key, kind in _CLAIM_TYPES.items():
            if key in claim and not isinstance(claim[key], kind):
                return f"a claim's {key} must be a {kind.__name__}"
    return None


def printed(findings: Findings) -> str:
    """The claims as plain lines for the terminal."""
    lines = [
        f"{findings.title}: {findings.reproduced} of {len(findings.claims)} "
        "claims reproduced"
    ]
    for c in findings.claims:
        mark = "reproduced    " if c.reproduced else "NOT reproduced"
        if not c.has_data:
            mark = "no data       "
        lines.append(f"  {mark}  {c.claim}: {c.measured} (target {c.target})")
    return "\n".join(lines)

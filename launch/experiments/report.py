"""An experiment's findings and the files they are written to.

Its table, the paper's claims against what we measured, as Markdown and JSON.
"""

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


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
            [c.claim, c.paper, c.target, c.measured, "✓" if c.reproduced else "✗"]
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
        if not claim.reproduced and claim.why_not:
            parts += [f"- **Not reproduced: {claim.claim}.** {claim.why_not}"]
    for note in findings.notes:
        parts += [f"- {note}"]
    return "\n".join(parts).rstrip() + "\n"


def write(findings: Findings, out: Path) -> None:
    """``results.md`` and ``results.json`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.md").write_text(markdown(findings))
    data = asdict(findings)
    (out / "results.json").write_text(json.dumps(data, indent=2, default=_plain) + "\n")


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def read(path: Path) -> Findings:
    """Findings back from a ``results.json``."""
    data = json.loads(path.read_text())
    data["claims"] = [Claim(**claim) for claim in data["claims"]]
    return Findings(**data)


def printed(findings: Findings) -> str:
    """The claims as plain lines for the terminal."""
    lines = [
        f"{findings.title}: {findings.reproduced} of {len(findings.claims)} "
        "claims reproduced"
    ]
    for c in findings.claims:
        mark = "reproduced    " if c.reproduced else "NOT reproduced"
        lines.append(f"  {mark}  {c.claim}: {c.measured} (target {c.target})")
    return "\n".join(lines)

"""``bcsr experiment NAME``: run an experiment's trials, analyse, write its report.

Outputs in ``--out``: ``results.md`` (the table, the figures and the claims),
``results.json`` (the same, for ``bcsr results``), the PNG figures, and
``outcomes.jsonl``, every trial's figures as it finished, so a run cut short keeps what
it measured.
"""

import json
import time
from dataclasses import asdict
from pathlib import Path

from launch.experiments import load
from launch.experiments.report import Findings, write
from launch.experiments.runner import run_trials
from launch.experiments.trials import Outcome


def run_experiment(
    name: str,
    trials: int,
    seed: int,
    quick: bool,
    out: Path,
    runtime: str = "local",
    workers: int | None = None,
) -> tuple[Findings, bool]:
    """Run experiment ``name`` and write its report to ``out``.

    Returns the findings and whether Ctrl-C cut the run short (the findings then
    cover the trials that finished).
    """
    experiment = load(name)
    if runtime not in experiment.RUNTIMES:
        raise ValueError(
            f"experiment {name} runs in {' or '.join(experiment.RUNTIMES)}, "
            f"not {runtime}"
        )
    planned = experiment.trials(trials, seed, quick, runtime)
    out.mkdir(parents=True, exist_ok=True)
    log_path = out / "outcomes.jsonl"
    started = time.perf_counter()
    with log_path.open("w") as log:

        def keep(outcome: Outcome) -> None:
            log.write(json.dumps(asdict(outcome), default=str) + "\n")
            log.flush()

        outcomes, interrupted = run_trials(
            planned, workers, f"bcsr experiment {name}", keep
        )
    findings = experiment.analyse(outcomes, quick, runtime)
    findings.settings = {
        **findings.settings,
        "trials": trials,
        "first seed": seed,
        "quick": quick,
        "wall time s": round(time.perf_counter() - started, 1),
    }
    if interrupted:
        findings.notes.append(
            f"Interrupted: {len(outcomes)} of {len(planned)} trials finished."
        )
    findings.figures = experiment.figures(outcomes, findings, out)
    write(findings, out)
    return findings, interrupted

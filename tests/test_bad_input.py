"""Bad input to every ``bcsr`` command: exit status 2 and one clear line, at once.

Each case runs the real command in a subprocess, as a user would, and expects a refusal
before anything is built or opened: never a traceback, never a silent hang.
"""

import subprocess
import sys

import pytest

BCSR = [sys.executable, "-m", "bcsr.launch"]
TIMEOUT_S = 30
"""A refusal comes before any run, bus or allocation: seconds at most."""


def bcsr(*arguments: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*BCSR, *arguments],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        stdin=subprocess.DEVNULL,
    )


def assert_refused(result: subprocess.CompletedProcess[str], *words: str) -> None:
    """Exit status 2, no traceback, and one error line that says ``words``."""
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1, result.stderr
    for word in words:
        assert word in errors[0], result.stderr


@pytest.mark.parametrize(
    "arguments",
    [
        ["sim", "--subunits", "100000"],
        ["sim", "--subunits", "1025"],
        ["world", "--subunits", "1025"],
        ["coordinator", "--subunits", "1025"],
        ["launch", "--subunits", "1025"],
    ],
)
def test_more_subunits_than_the_protocol_carries(arguments: list[str]) -> None:
    assert_refused(bcsr(*arguments), "subunits must be at most 1024")


def test_the_most_subunits_the_protocol_carries_runs() -> None:
    result = bcsr("sim", "--subunits", "1024", "--max-time", "0.1", "--json")
    assert result.returncode == 0, result.stderr
    assert '"subunits": 1024' in result.stdout


@pytest.mark.parametrize(
    "arguments",
    [
        ["sim", "--max-time", "1e308"],
        ["launch", "--clock", "lockstep", "--align", "--max-time", "1e308"],
        ["world", "--max-time", "1e300"],
        ["coordinator", "--max-time", "2592001"],
    ],
)
def test_a_run_longer_than_30_days(arguments: list[str]) -> None:
    assert_refused(bcsr(*arguments), "--max-time", "at most 2592000 s (30 days)")

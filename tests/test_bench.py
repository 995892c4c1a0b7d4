"""``bcsr bench`` as a user meets it, run as a real command."""

import os
import subprocess
import sys


def test_bench_env_without_mpe2_skips_the_comparison(tmp_path) -> None:
    # A stub package earlier on the path than the installed one makes
    # ``from mpe2 import simple_spread_v3`` fail as it does where MPE2 is not installed.
    stub = tmp_path / "mpe2"
    stub.mkdir()
    (stub / "__init__.py").write_text('raise ImportError("MPE2 absent (test stub)")\n')
    environment = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(
            filter(None, (str(tmp_path), os.environ.get("PYTHONPATH")))
        ),
    }
    result = subprocess.run(
        [sys.executable, "-m", "bcsr.launch", "bench", "env"],
        capture_output=True,
        text=True,
        timeout=120,
        env=environment,
    )
    assert "MPE2 simple_spread_v3" not in result.stdout  # the stub really hid it
    assert "skipped" in result.stdout
    assert "pip install -e '.[bench]'" in result.stdout
    verdict = next(
        line for line in result.stdout.splitlines() if line.startswith("goals:")
    )
    assert "mpe2" not in verdict.lower()
    # The exit status follows the goals that were measured (this machine's speed).
    assert result.returncode == (1 if "MISSED" in verdict else 0), result.stderr


def test_seconds_is_refused_where_it_does_not_apply() -> None:
    for what in ("runtime", "env"):
        result = subprocess.run(
            [sys.executable, "-m", "bcsr.launch", "bench", what, "--seconds", "5"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert result.returncode == 2
        assert "--seconds applies to 'bench physics' only" in result.stderr

"""bcsr installs one import name: a lab's ``launch`` or ``agents`` cannot shadow it."""

import json
import os
import subprocess
import sys
import tomllib
from importlib.metadata import version
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = {"agents": "bcsr.agents", "world": "bcsr.world", "launch": "bcsr.launch"}


def test_every_package_folder_is_installed():
    configuration = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"][
        "setuptools"
    ]
    mapped = {v: k for k, v in configuration["package-dir"].items()}
    assert mapped == FOLDERS
    found = {
        FOLDERS[init.relative_to(ROOT).parts[0]]
        + "".join(f".{part}" for part in init.relative_to(ROOT).parts[1:-1])
        for folder in FOLDERS
        for init in (ROOT / folder).rglob("__init__.py")
    }
    assert found == set(configuration["packages"])


def _shadowing_path(tmp_path: Path) -> dict[str, str]:
    """An environment whose sys.path finds stub ``launch`` and ``agents`` first."""
    for name in ("launch", "agents", "world"):
        stub = tmp_path / "stubs" / name
        stub.mkdir(parents=True)
        (stub / "__init__.py").write_text(f"raise ImportError('the stub {name}')\n")
    return {**os.environ, "PYTHONPATH": str(tmp_path / "stubs")}


def test_stub_packages_on_the_path_do_not_shadow_bcsr(tmp_path):
    environment = _shadowing_path(tmp_path)
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "import importlib.util, bcsr.world.bcsr_v1 as m\n"
            "assert importlib.util.find_spec('launch').origin.startswith("
            f"{str(tmp_path)!r})\n"
            "env = m.parallel_env(max_cycles=3)\n"
            "env.reset(seed=0)\n"
            "print(len(env.agents))",
        ],
        env=environment,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    )
    assert probe.stdout.strip() == "12"
    launched = subprocess.run(
        [
            sys.executable,
            "-m",
            "bcsr.launch",
            "launch",
            "--subunits",
            "6",
            "--clock",
            "lockstep",
            "--max-time",
            "1",
            "--json",
        ],
        env=environment,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert launched.returncode == 0, launched.stderr
    summary = json.loads(launched.stdout.splitlines()[-1])
    assert len(summary["agents"]) == 6
    assert summary["time_s"] >= 1.0 - 1e-9


def test_experiments_load_under_their_import_name(tmp_path):
    # Each experiment is loaded by name: from the package, not from a folder on the
    # path (with stubs first on the path, a folder import fails at once).
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "bcsr.launch",
            "experiment",
            "shapes",
            "--quick",
            "--trials",
            "1",
            "--out",
            str(tmp_path / "out"),
            "--json",
        ],
        env=_shadowing_path(tmp_path),
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)[0]["experiment"] == "shapes"


def test_the_folders_do_not_import_as_packages_in_the_tests():
    import importlib

    with pytest.raises(ImportError, match="import bcsr.launch, not launch"):
        importlib.import_module("launch.cli")


def test_version_is_the_installed_one():
    result = subprocess.run(
        [sys.executable, "-m", "bcsr.launch", "--version"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stdout.strip() == f"bcsr {version('bcsr')}"


def test_the_installed_version_is_pyprojects():
    written = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert version("bcsr") == written, (
        f"bcsr is installed as {version('bcsr')}, pyproject.toml says {written}: "
        "reinstall it (pip install -e .)"
    )

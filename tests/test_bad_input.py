"""Bad input to every ``bcsr`` command: exit status 2 and one clear line, at once.

Each case runs the real command in a subprocess, as a user would, and expects a refusal
before anything is built or opened: never a traceback, never a silent hang.
"""

import json
import math
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from bcsr.world.runtime.recording import Recorder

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


@pytest.mark.parametrize(
    ("arguments", "flag", "says"),
    [
        (["launch", "--listen", "foo"], "--listen", "<protocol>/<address>"),
        (["agent", "--id", "0", "--connect", "bogus://x"], "--connect", "protocol"),
        (
            ["agent", "--id", "0", "--connect", "tcp/127.0.0.1:notaport"],
            "--connect",
            "0..65535",
        ),
        (["world", "--listen", "tcp/127.0.0.1:70000"], "--listen", "0..65535"),
        (["coordinator", "--connect", "tcp/::1:7447"], "--connect", "brackets"),
        (["bridge", "--connect", "tcp/1.2.3.4"], "--connect", "HOST:PORT"),
        (["router", "--listen", "tcp/999.1.1.1:7447"], "--listen", "IPv4"),
    ],
)
def test_a_bad_endpoint_is_refused_at_once(
    arguments: list[str], flag: str, says: str
) -> None:
    # An agent used to retry such an endpoint forever, saying nothing.
    assert_refused(bcsr(*arguments), flag, says)


def test_a_valid_endpoint_off_loopback_still_launches() -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    result = bcsr(
        "launch",
        "--listen",
        f"tcp/0.0.0.0:{port}",
        "--clock",
        "lockstep",
        "--subunits",
        "6",
        "--max-time",
        "0.5",
        "--json",
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["endpoint"] == f"tcp/0.0.0.0:{port}"


@pytest.mark.parametrize(
    "arguments",
    [
        ["--clock", "lockstep", "--lockstep-timeout", "1e308"],
        ["--join-timeout", "1e308"],
        ["--lockstep-timeout", "86401"],
    ],
)
def test_a_world_timeout_longer_than_a_day(arguments: list[str]) -> None:
    assert_refused(bcsr("world", *arguments), "timeout", "at most 86400 (a day)")


@pytest.mark.parametrize(
    ("arguments", "flag"),
    [
        (["sim", "--target", "1.7e308,1.7e308", "--json"], "--target"),
        (["sim", "--target=-1001,0"], "--target"),
        (["launch", "--target", "0,2000"], "--target"),
        (["coordinator", "--target", "5000,0"], "--target"),
        (
            ["sim", "--arena", "corridor", "--corridor-width", "1e308"],
            "--corridor-width",
        ),
        (["world", "--corridor-width", "1001"], "--corridor-width"),
    ],
)
def test_a_place_beyond_the_arena_bound(arguments: list[str], flag: str) -> None:
    assert_refused(bcsr(*arguments), flag, "1000 m (1 km, the arena's bound)")


def test_json_at_the_arena_bound_is_strict_json() -> None:
    result = bcsr("sim", "--target=-1000,1000", "--max-time", "0.1", "--json")
    assert result.returncode == 0, result.stderr

    def refuse(constant: str) -> None:
        raise AssertionError(f"{constant} is not JSON")

    summary = json.loads(result.stdout, parse_constant=refuse)
    assert summary["target_m"] == [-1000.0, 1000.0]


SUBUNITS = 12
HEADER = {"robot": "robot", "subunits": SUBUNITS, "spacing_m": 0.18, "walls": []}


def frame(t: float = 0.0, **changes: object) -> dict[str, object]:
    """A frame record as the world writes it, with ``changes``."""
    angles = [2 * math.pi * i / SUBUNITS for i in range(SUBUNITS)]
    return {
        "kind": "frame",
        "t": t,
        "x": [0.3 * math.cos(a) for a in angles],
        "y": [0.3 * math.sin(a) for a in angles],
        "th": [a + math.pi / 2 for a in angles],
        "centre": [0.0, 0.0],
        "goal": {"target": [2.0, 0.0], "desired": None},
        "failed": [],
        "jam": 0.0,
        "eta": [0] * SUBUNITS,
        **changes,
    }


def recording(path: Path, header: dict, *frames: dict) -> Path:
    recorder = Recorder(path, header)
    for record in frames:
        recorder.write(record)
    recorder.close()
    return path


@pytest.mark.parametrize("command", ["render", "plot"])
@pytest.mark.parametrize(
    ("header", "changes", "says"),
    [
        ({}, {"failed": [99]}, "failed ids [99] are not subunits 0..11"),
        ({}, {"x": [math.nan] * SUBUNITS}, "x must be 12 finite numbers"),
        ({}, {"eta": [0, 0, 0]}, "eta must be 12 values"),
        ({"subunits": 1e12}, {}, "subunits must be a whole number 1..1024"),
    ],
)
def test_a_recording_that_cannot_be_drawn(
    tmp_path: Path, command: str, header: dict, changes: dict, says: str
) -> None:
    record = recording(
        tmp_path / "run.msgpack", {**HEADER, **header}, frame(), frame(0.1, **changes)
    )
    output = tmp_path / "out.gif"
    assert_refused(bcsr(command, str(record), "-o", str(output)), says)
    assert not output.exists()


@pytest.mark.parametrize("command", ["render", "plot"])
def test_an_output_under_a_regular_file(tmp_path: Path, command: str) -> None:
    record = recording(tmp_path / "run.msgpack", HEADER, frame(), frame(0.1))
    (tmp_path / "file").write_text("")
    result = bcsr(command, str(record), "-o", str(tmp_path / "file" / "out.png"))
    assert_refused(result, "is a file, not a folder")


@pytest.mark.parametrize("command", ["render", "plot"])
def test_a_recording_cut_short_still_draws_to_its_last_whole_frame(
    tmp_path: Path, command: str
) -> None:
    record = recording(
        tmp_path / "run.msgpack", HEADER, frame(), frame(0.1), frame(0.2)
    )
    record.write_bytes(record.read_bytes()[:-7])  # the recorder died mid-frame
    output = tmp_path / "out.png"
    result = bcsr(command, str(record), "-o", str(output))
    assert result.returncode == 0, result.stderr
    assert output.stat().st_size > 1000


@pytest.mark.parametrize(
    "arguments",
    [
        ["sim", "--max-time", "0.1", "--out", "{file}/run"],
        ["launch", "--out", "{file}/run"],
        ["launch", "--record", "{file}/run.msgpack"],
        ["world", "--record", "{file}/run.msgpack"],
    ],
)
def test_run_outputs_under_a_regular_file_are_refused_before_the_run(
    tmp_path: Path, arguments: list[str]
) -> None:
    (tmp_path / "file").write_text("")
    given = [argument.format(file=tmp_path / "file") for argument in arguments]
    assert_refused(bcsr(*given), "is a file, not a folder")


def test_a_huge_rotation_is_the_same_rotation_within_a_turn():
    result = bcsr("sim", "--rotation", "1e9", "--max-time", "1", "--json")
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize("flag", ["--max-time", "--join-timeout"])
def test_the_bridge_bounds_its_times(flag):
    assert_refused(bcsr("bridge", "--robot", "robot.toml", flag, "1e308"), flag)

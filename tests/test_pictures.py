"""Pictures of runs with no data: a recording with only its header, or one frame."""

import math

from PIL import Image

from bcsr.launch import replay
from bcsr.launch.pictures import write_gif, write_plot
from bcsr.launch.replay import history_from_recording, write_pictures
from bcsr.world.runtime.recording import Recorder

SUBUNITS = 12
HEADER = {"robot": "robot", "subunits": SUBUNITS, "spacing_m": 0.18, "walls": []}
"""What the world process writes (spacing and walls from the simulation)."""


def header_only_recording(path):
    # A run stopped before its first tick leaves exactly this: the header record.
    Recorder(path, HEADER).close()
    return path


def one_frame_recording(path, goal=None):
    recorder = Recorder(path, HEADER)
    angles = [2 * math.pi * i / SUBUNITS for i in range(SUBUNITS)]
    recorder.write(
        {
            "kind": "frame",
            "t": 0.0,
            "x": [0.3 * math.cos(a) for a in angles],
            "y": [0.3 * math.sin(a) for a in angles],
            "th": [a + math.pi / 2 for a in angles],
            "centre": [0.0, 0.0],
            "goal": goal,
            "failed": [],
            "jam": 0.0,
            "eta": [0] * SUBUNITS,
        }
    )
    recorder.close()
    return path


def test_header_only_recording_draws_nothing_and_says_so(tmp_path, capsys) -> None:
    record = header_only_recording(tmp_path / "run.msgpack")
    out = tmp_path / "out"
    history = history_from_recording(record)
    assert len(history) == 0
    assert write_gif(history, out / "direct.gif") is None
    assert write_plot(history, out / "direct.png") is None
    assert write_pictures(record, out) == {}
    error = capsys.readouterr().err
    assert "no run.gif" in error and "no run.png" in error
    assert "no data" in error
    assert not out.exists() or not any(out.iterdir())


def test_render_of_a_header_only_recording_fails_with_a_message(
    tmp_path,
    capsys,
) -> None:
    record = header_only_recording(tmp_path / "run.msgpack")
    output = tmp_path / "run.gif"
    assert replay.main(["render", str(record), "-o", str(output)]) == 1
    assert "no data" in capsys.readouterr().err
    assert not output.exists()


def test_one_frame_without_a_goal_draws_the_robot_but_no_plot(tmp_path, capsys) -> None:
    record = one_frame_recording(tmp_path / "run.msgpack")
    written = write_pictures(record, tmp_path)
    assert set(written) == {"gif"}  # no metric to plot before the first goal
    with Image.open(written["gif"]) as gif:
        assert gif.n_frames == 1
    assert "no run.png" in capsys.readouterr().err


def test_one_frame_with_a_target_draws_both(tmp_path) -> None:
    record = one_frame_recording(
        tmp_path / "run.msgpack", goal={"target": [2.0, 0.0], "desired": None}
    )
    written = write_pictures(record, tmp_path)
    assert set(written) == {"gif", "plot"}
    with Image.open(written["plot"]) as plot:
        assert plot.size[0] > 300

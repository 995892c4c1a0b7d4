"""``bcsr render FILE -o OUT.gif`` and ``bcsr plot FILE -o OUT.png``.

Pictures of a recorded run (``bcsr.world.runtime.recording``), drawn as ``bcsr sim``
draws its own runs.
"""

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bcsr.agents.alignment import normalised_alignment
from bcsr.agents.policy import target_direction_rad
from bcsr.launch.history import History
from bcsr.world.coordinator.shapes import shape_rms_error_m
from bcsr.world.runtime.recording import (
    check_frame,
    check_header,
    read_records,
    unwritable,
)


def history_from_recording(path: Path) -> History:
    """The History of a recorded run; raises ValueError if the file holds no run.

    A recording with a header and no frames (a run stopped before its first tick) is
    a run with no data, not a bad file: its History is empty, and the pictures code
    draws nothing from it. A header or frame that cannot be drawn (a size past the
    protocol's, a NaN, a list of the wrong length, a failed id that is no subunit's)
    is a ValueError naming it, raised before anything is allocated for it.
    """
    records = iter(read_records(path))
    header = next(records, None)
    if header is None or header.get("kind") != "header":
        raise ValueError(f"{path} is not a bcsr recording (no header)")
    subunits = check_header(header)
    history = History(
        subunit_count=subunits,
        subunit_spacing_m=float(header["spacing_m"]),
        walls=[tuple(map(tuple, wall)) for wall in header.get("walls", [])],
    )
    frames = []
    for record in records:
        if record.get("kind") == "frame":
            try:
                check_frame(record, subunits)
            except ValueError as error:
                raise ValueError(f"frame {len(frames)}: {error}") from None
            frames.append(record)
    # The task's target or shape is fixed for a run: take it from any frame's goal
    # (frame 0 has none yet), so every frame gets the same metrics.
    goals = [frame["goal"] for frame in frames if frame.get("goal")]
    if goals and goals[-1].get("target") is not None:
        history.target_m = tuple(goals[-1]["target"])
    if goals and goals[-1].get("desired") is not None:
        history.desired_positions_m = np.array(goals[-1]["desired"])
    for record in frames:
        positions = np.column_stack([record["x"], record["y"]])
        headings = np.array(record["th"])
        failed = np.zeros(history.subunit_count, dtype=bool)
        failed[record["failed"]] = True
        metrics: dict[str, float] = {}
        alpha = None
        if history.target_m is not None:
            alpha = target_direction_rad(record["centre"], history.target_m)
            metrics["distance_m"] = math.dist(record["centre"], history.target_m)
            metrics["normalised_alignment"] = normalised_alignment(
                (headings - alpha).tolist()
            )
        if history.desired_positions_m is not None:
            metrics["shape_rms_m"] = shape_rms_error_m(
                positions, history.desired_positions_m
            )
        history.append(
            record["t"],
            positions,
            headings,
            np.array(record["eta"], dtype=np.int8),
            failed,
            record["jam"],
            alpha,
            metrics,
        )
    return history


def write_pictures(record: Path, out: Path) -> dict[str, str]:
    """run.gif and run.png of a recording into ``out``: the paths written, by kind.

    A picture with no data to draw is not written; that is said on standard error
    and left out of the result, so the run's summary still prints.
    """
    from bcsr.launch.pictures import write_gif, write_plot

    history = history_from_recording(record)
    written = {}
    for kind, writer, name in (
        ("gif", write_gif, "run.gif"),
        ("plot", write_plot, "run.png"),
    ):
        path = writer(history, out / name)
        if path is None:
            print(
                f"no {name}: {record} has no data to draw ({len(history)} frames)",
                file=sys.stderr,
            )
        else:
            written[kind] = str(path)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """``render`` or ``plot`` (the first argument), then FILE -o OUT."""
    argv = list(argv or [])
    command = argv.pop(0) if argv and argv[0] in ("render", "plot") else "render"
    parser = argparse.ArgumentParser(
        prog=f"bcsr {command}",
        description=(
            "Draw a recorded run as an animated GIF."
            if command == "render"
            else "Plot a recorded run: distance to target and NA over time, "
            "failures marked."
        ),
    )
    parser.add_argument("file", help="a recording made with --record")
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        help="the GIF to write" if command == "render" else "the PNG to write",
    )
    arguments = parser.parse_args(argv)
    from bcsr.launch.pictures import write_gif, write_plot

    problem = unwritable(arguments.output)
    if problem:
        parser.error(f"-o {arguments.output}: {problem}")
    try:
        history = history_from_recording(Path(arguments.file))
    except (OSError, ValueError, KeyError, TypeError) as error:
        parser.error(f"cannot read {arguments.file}: {error}")
    writer = write_gif if command == "render" else write_plot
    try:
        written = writer(history, Path(arguments.output))
    except OSError as error:
        parser.error(f"cannot write {arguments.output}: {error.strerror or error}")
    if written is None:
        print(
            f"bcsr {command}: no data in {arguments.file} ({len(history)} frames); "
            f"{arguments.output} not written",
            file=sys.stderr,
        )
        return 1
    print(written)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""Recording a run as a msgpack stream that survives a crash of the recorder.

A record file is a sequence of msgpack maps: one ``header``, then ``frame`` (one per
control tick) and ``event`` records as they happen. Each record is written whole and
flushed to the operating system at once, so if the recording process dies, every
record but a possibly half-written last one is on disk, and ``read_records`` stops
cleanly before the broken tail. ``check_header`` and ``check_frame`` say what in a
record (hand-made, or damaged) a reader cannot use, before it allocates anything.
"""

import math
import os
import reprlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import msgpack

from bcsr.agents.protocol import MAX_SUBUNITS

RECORD_VERSION = 1

MAX_COORDINATE_M = 1e6
"""The farthest from the origin a recorded position, wall or target may be, on either
axis, for a reader to take it: 1000 km. A run's target lies within 1 km and its robot
drives 4 cm/s at most, under 100 km in the longest run (30 days); past some bound the
drawing's arithmetic overflows (a picture of 1e308 m is no picture)."""


class Recorder:
    """Appends records to a file, flushing each one."""

    def __init__(self, path: str | os.PathLike[str], header: dict[str, Any]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: BinaryIO = open(self.path, "wb")
        self.write({"kind": "header", "version": RECORD_VERSION, **header})

    def write(self, record: dict[str, Any]) -> None:
        """Write one record and hand it to the operating system."""
        self._file.write(msgpack.packb(record, use_bin_type=True))
        self._file.flush()

    def close(self) -> None:
        """Close the file."""
        self._file.close()


def unwritable(path: str | os.PathLike[str]) -> str | None:
    """Why no file can be written at ``path``, or None if one can.

    Its folders may be missing (the writer makes them), but not stand in the way: a
    regular file where a folder must go, a folder in the file's place, or a folder
    that is not writable. Checked before a run or a drawing, not after it.
    """
    path = Path(path)
    if path.is_dir():
        return f"{path} is a folder; give a file's name"
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        return f"{folder} is a file, not a folder"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"{folder} is not writable"
    return None


def read_records(path: str | os.PathLike[str]) -> Iterator[dict[str, Any]]:
    """Every complete record of a file, in order; a truncated last record is skipped."""
    with open(path, "rb") as file:
        unpacker = msgpack.Unpacker(file, raw=False, strict_map_key=False)
        while True:
            try:
                record = unpacker.unpack()
            except msgpack.OutOfData:
                return
            except (ValueError, msgpack.UnpackException):
                return  # the tail was cut mid-record
            if isinstance(record, dict):
                yield record


def _real(value: Any, low: float = -math.inf, high: float = math.inf) -> bool:
    """Whether ``value`` is a finite number (not a bool) within ``low``..``high``."""
    return (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and low <= value <= high
    )


def _whole(value: Any, low: int, high: int) -> bool:
    """Whether ``value`` is an int (not a bool) within ``low``..``high``."""
    return (
        isinstance(value, int) and not isinstance(value, bool) and low <= value <= high
    )


def _coordinates(value: Any, count: int | None = None) -> bool:
    """Whether ``value`` lists ``count`` coordinates (any number if None) in bounds."""
    return (
        isinstance(value, list)
        and (count is None or len(value) == count)
        and all(_real(v, -MAX_COORDINATE_M, MAX_COORDINATE_M) for v in value)
    )


def _points(value: Any, count: int | None = None) -> bool:
    """Whether ``value`` lists ``count`` (x, y) points (any if None) in bounds."""
    return (
        isinstance(value, list)
        and (count is None or len(value) == count)
        and all(_coordinates(point, 2) for point in value)
    )


def check_header(header: dict[str, Any]) -> int:
    """The number of subunits of a header record; ValueError if a reader cannot use it.

    Checked before a reader allocates anything for the run: ``subunits`` must be
    1..MAX_SUBUNITS (the wire protocol's), ``spacing_m`` positive, walls in bounds.
    """
    subunits: Any = header.get("subunits")
    if not _whole(subunits, 1, MAX_SUBUNITS):
        raise ValueError(
            f"header: subunits must be a whole number 1..{MAX_SUBUNITS} (the wire "
            f"protocol's limit), got {reprlib.repr(subunits)}"
        )
    spacing = header.get("spacing_m")
    if not _real(spacing, 0.0, MAX_COORDINATE_M) or spacing == 0:
        raise ValueError(
            f"header: spacing_m must be a positive length, got {reprlib.repr(spacing)}"
        )
    walls = header.get("walls", [])
    if not (isinstance(walls, list) and all(_points(wall, 2) for wall in walls)):
        raise ValueError(
            f"header: walls must be a list of [[x, y], [x, y]] within "
            f"±{MAX_COORDINATE_M:.15g} m"
        )
    return subunits


def check_frame(frame: dict[str, Any], subunits: int) -> None:
    """ValueError saying what in a frame record a reader cannot use, if anything.

    Every per-subunit list has one finite value per subunit (positions within
    ``MAX_COORDINATE_M``), η is -1, 0 or 1, failed ids are subunits', the jam level is
    0..1, and a goal's target and desired positions are in bounds.
    """
    n = subunits
    problems = []
    if not _real(frame.get("t")):
        problems.append(f"t must be a finite time, got {reprlib.repr(frame.get('t'))}")
    for key in ("x", "y"):
        if not _coordinates(frame.get(key), n):
            problems.append(
                f"{key} must be {n} finite numbers within ±{MAX_COORDINATE_M:.15g} m"
            )
    headings = frame.get("th")
    if not (
        isinstance(headings, list)
        and len(headings) == n
        and all(_real(v) for v in headings)
    ):
        problems.append(f"th must be {n} finite numbers")
    if not _coordinates(frame.get("centre"), 2):
        problems.append("centre must be a finite [x, y] in bounds")
    eta = frame.get("eta")
    if not (
        isinstance(eta, list) and len(eta) == n and all(_whole(v, -1, 1) for v in eta)
    ):
        problems.append(f"eta must be {n} values of -1, 0 or 1")
    failed = frame.get("failed")
    if not isinstance(failed, list):
        problems.append(f"failed must list subunit ids, got {reprlib.repr(failed)}")
    elif not all(_whole(i, 0, n - 1) for i in failed):
        strangers = [i for i in failed if not _whole(i, 0, n - 1)]
        problems.append(
            f"failed ids {reprlib.repr(strangers)} are not subunits 0..{n - 1}"
        )
    if not _real(frame.get("jam"), 0.0, 1.0):
        problems.append(f"jam must be 0..1, got {reprlib.repr(frame.get('jam'))}")
    goal = frame.get("goal")
    if goal is not None:
        if not isinstance(goal, dict):
            problems.append("goal must be a map")
        else:
            target, desired = goal.get("target"), goal.get("desired")
            if target is not None and not _coordinates(target, 2):
                problems.append("goal target must be a finite [x, y] in bounds")
            if desired is not None and not _points(desired, n):
                problems.append(f"goal desired must be {n} finite [x, y] in bounds")
    if problems:
        raise ValueError("; ".join(problems))

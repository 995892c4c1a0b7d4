"""Recording a run as a msgpack stream that survives a crash of the recorder.

A record file is a sequence of msgpack maps: one ``header``, then ``frame`` (one per
control tick) and ``event`` records as they happen. Each record is written whole and
flushed to the operating system at once, so if the recording process dies, every
record but a possibly half-written last one is on disk, and ``read_records`` stops
cleanly before the broken tail.
"""

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import msgpack

RECORD_VERSION = 1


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

"""Stopping a process on SIGTERM or SIGINT without deadlocking it.

A Python signal handler runs in the main thread between two bytecodes, wherever the
main thread is. Inside ``Event.wait`` or ``Condition.wait`` it may be holding the very
lock that ``Event.set`` or ``notify`` takes, and a handler that calls them then waits
on itself forever. It happened: an agent whose launcher was SIGKILLed got its SIGTERM
inside ``Event.wait`` and hung in ``Event.set``, an orphan. So the handler here only
writes a byte to a pipe, which takes no lock (``write`` is async-signal-safe), and a
thread of its own reads the pipe and does the stopping, where locks are fine.

Plain Python, no numpy: the agent process uses it.
"""

import os
import signal
import threading
from collections.abc import Callable, Iterable

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


def on_stop_signals(
    stop: Callable[[], None], signals: Iterable[int] = STOP_SIGNALS
) -> None:
    """Call ``stop`` (on a thread of its own) each time one of ``signals`` comes.

    Call it from the main thread (Python installs handlers only there). ``stop`` must
    be safe to call more than once and from any thread.
    """
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)

    def handler(signum: int, frame: object) -> None:
        try:
            os.write(write_fd, b"s")
        except BlockingIOError:
            pass  # the pipe is full: a stop is pending already

    def watch() -> None:
        while os.read(read_fd, 4096):
            stop()

    threading.Thread(target=watch, name="bcsr-stop-signals", daemon=True).start()
    for number in signals:
        signal.signal(number, handler)

"""A stop signal never deadlocks the process it stops (``bcsr.agents.stopping``)."""

import subprocess
import sys
import textwrap

STORM = textwrap.dedent(
    """
    import signal, threading, time
    from bcsr.agents.stopping import on_stop_signals

    stopped = threading.Event()
    on_stop_signals(stopped.set, signals=(signal.SIGALRM,))
    # A signal every millisecond while the main thread sits in Event.wait, as an
    # agent's does: a handler that called stopped.set() itself would sooner or later
    # land inside wait's own lock and hang there (or overflow the stack, nesting).
    signal.setitimer(signal.ITIMER_REAL, 0.001, 0.001)
    waits = woken = 0
    start = time.monotonic()
    while time.monotonic() - start < 2.0:
        stopped.clear()
        woken += stopped.wait(0.0002)
        waits += 1
    signal.setitimer(signal.ITIMER_REAL, 0)
    print(waits, woken)
    """
)


def test_a_storm_of_signals_during_waits_never_hangs_and_each_stops():
    run = subprocess.run(
        [sys.executable, "-c", STORM], capture_output=True, text=True, timeout=60
    )
    assert run.returncode == 0, run.stderr[-2000:]
    waits, woken = map(int, run.stdout.split())
    assert waits > 100
    assert woken > 0  # the stops did arrive, from the watcher thread

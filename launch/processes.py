"""Child processes of ``bcsr launch``: one process group each, stopped without orphans.

As honcho's ``Process``/``Manager``: every child gets its own session (process group),
stopping sends SIGTERM to the group, waits a grace period, then SIGKILL. Unlike honcho,
one child dying is an event to report, not a reason to stop the others. A child also
dies with the launcher: Linux sends it SIGTERM when the launcher ends, however it ends
(``prctl(PR_SET_PDEATHSIG)``), so not even a SIGKILL to the launcher leaves orphans.
"""

import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

GRACE_S = 3.0
"""How long a child may take to stop after SIGTERM before it is killed: longer than an
agent's longest wait (its 2 s watchdog)."""


@dataclass
class Child:
    """One child process."""

    name: str
    argv: list[str]
    log_path: Path | None = None
    popen: subprocess.Popen | None = None
    started_at: float = 0.0
    exit_code: int | None = None
    killed_at: float | None = None
    history: list[int] = field(default_factory=list)

    @property
    def pid(self) -> int | None:
        """The process id, or None if never started."""
        return self.popen.pid if self.popen is not None else None

    def running(self) -> bool:
        """Whether the process has been started and has not exited."""
        return self.popen is not None and self.popen.poll() is None


Spawner = Callable[[Sequence[str], object], subprocess.Popen]


PR_SET_PDEATHSIG = 1
"""Linux ``prctl`` option: the signal a process gets when its parent ends."""


def _die_with_parent(parent_pid: int) -> Callable[[], None]:
    """A ``preexec_fn`` that makes the child get SIGTERM when the launcher ends.

    The C library is looked up here, in the parent: between fork and exec the child
    should do as little as it can (other threads' locks are frozen in it).
    """
    prctl = ctypes.CDLL(None, use_errno=True).prctl

    def arrange() -> None:
        prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent_pid:  # the launcher ended before prctl took hold
            os._exit(1)

    return arrange


def spawn_in_own_group(argv: Sequence[str], log_file: object) -> subprocess.Popen:
    """Start ``argv`` in a new session, so its whole group can be signalled.

    It ends with this process, where the platform can arrange it (Linux).
    """
    return subprocess.Popen(
        list(argv),
        stdin=subprocess.DEVNULL,
        stdout=log_file,
        stderr=subprocess.STDOUT,
        start_new_session=True,
        preexec_fn=_die_with_parent(os.getpid()) if sys.platform == "linux" else None,
    )


def python_module(module: str, *arguments: str) -> list[str]:
    """The argv to run ``python -m module arguments`` with this interpreter."""
    return [sys.executable, "-m", module, *arguments]


def agent_command(subunit_id: int, robot: str, endpoint: str, *flags: str) -> list[str]:
    """The argv of one subunit's agent process, connecting to ``endpoint``.

    Run as ``python -m agents.agent_process``, not through ``bcsr``, so the process
    loads nothing but the agent's own modules.
    """
    return python_module(
        "bcsr.agents.agent_process",
        "--id",
        str(subunit_id),
        "--robot",
        robot,
        "--connect",
        endpoint,
        *flags,
    )


class ProcessGroup:
    """Starts, watches and stops the children of one launch."""

    def __init__(
        self,
        log_directory: Path | None = None,
        spawn: Spawner = spawn_in_own_group,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.children: dict[str, Child] = {}
        self.exited: list[tuple[Child, int, int]] = []
        """Every process that ended, in order: (child, its pid, its exit code)."""
        self.log_directory = log_directory
        self.spawn = spawn
        self.clock = clock

    def start(self, name: str, argv: list[str]) -> Child:
        """Start (or restart) child ``name`` running ``argv``, logging to its file.

        A child restarted while it still runs is killed first: two processes with
        one name would leave one unwatched, and it would outlive the launch.
        """
        child = self.children.get(name) or Child(name, argv)
        if child.popen is not None:
            if child.running():
                self.kill(name)
            child.popen.wait()
            self.poll()  # its exit is recorded before the next process replaces it
        if self.log_directory is not None:
            self.log_directory.mkdir(parents=True, exist_ok=True)
            child.log_path = self.log_directory / f"{name}.log"
            log_file = open(child.log_path, "ab")
        else:
            log_file = subprocess.DEVNULL
        child.popen = self.spawn(argv, log_file)
        if log_file is not subprocess.DEVNULL:
            log_file.close()
        child.started_at = self.clock()
        child.exit_code = None
        child.killed_at = None
        child.history.append(child.popen.pid)
        self.children[name] = child
        return child

    def kill(self, name: str) -> float:
        """SIGKILL one child's group, as a fault; returns the wall time it was sent.

        The time is taken before the signal, so no detection can precede it.
        """
        child = self.children[name]
        child.killed_at = self.clock()
        if child.popen is not None and child.running():
            _signal_group(child, signal.SIGKILL)
        return child.killed_at

    def poll(self) -> list[Child]:
        """Children that exited since the last poll."""
        exited = []
        for child in self.children.values():
            if child.popen is not None and child.exit_code is None:
                code = child.popen.poll()
                if code is not None:
                    child.exit_code = code
                    exited.append(child)
                    self.exited.append((child, child.popen.pid, code))
        return exited

    def stop_all(self, grace_s: float = GRACE_S) -> None:
        """SIGTERM every running child's group, wait, then SIGKILL what is left."""
        running = [c for c in self.children.values() if c.running()]
        for child in running:
            _signal_group(child, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for child in running:
            remaining = max(0.0, deadline - time.monotonic())
            try:
                child.popen.wait(remaining)
            except subprocess.TimeoutExpired:
                _signal_group(child, signal.SIGKILL)
                child.popen.wait()
        self.poll()


def _signal_group(child: Child, signum: int) -> None:
    try:
        os.killpg(child.popen.pid, signum)
    except ProcessLookupError:
        pass

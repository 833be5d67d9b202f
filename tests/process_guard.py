"""Deadlines for tests that start processes: no test can hang CI, and none leaves one behind.

Every test has a deadline (``@pytest.mark.deadline(seconds)``, default ``DEFAULT_DEADLINE``).
When it passes, the test fails with the command lines of the child processes still running.
A hang in C code, where no Python signal handler runs, is ended by faulthandler a little later:
it prints every thread's stack and exits, so CI fails instead of waiting. After each test, child
processes it started and left running are stopped and named in an error.
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import signal
import sys
import time
from pathlib import Path

#: s a test may take unless its ``deadline`` marker says otherwise.
DEFAULT_DEADLINE = 300.0
#: s after the deadline before faulthandler ends the whole test process.
HARD_MARGIN = 60.0


class DeadlineError(Exception):
    """A test ran past its deadline."""


def _parents() -> dict[int, int]:
    """pid -> parent pid of every process visible in /proc."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        # The command name may hold spaces and parentheses: the fields follow the last ')'.
        fields = stat[stat.rindex(")") + 2 :].split()
        if fields[0] != "Z":
            parents[int(entry.name)] = int(fields[1])
    return parents


def descendants(root: int | None = None) -> set[int]:
    """Running (not zombie) descendants of ``root`` (this process)."""
    root = os.getpid() if root is None else root
    parents = _parents()
    found: set[int] = set()
    frontier = {root}
    while frontier:
        frontier = {pid for pid, ppid in parents.items() if ppid in frontier} - found
        found |= frontier
    return found


def describe(pids: set[int]) -> str:
    """The command lines of ``pids``, shortened, for a failure message."""
    names = []
    for pid in sorted(pids):
        try:
            argv = (Path("/proc") / str(pid) / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        text = " ".join(a.decode(errors="replace") for a in argv if a)
        names.append(f"pid {pid}: {text[:160]}")
    return "; ".join(names) or "no child process"


class Deadline:
    """Arms SIGALRM (and faulthandler as the backstop) for one test."""

    def __init__(self, seconds: float, name: str, keep: set[int] | None = None) -> None:
        self.seconds = seconds
        self.name = name
        self.keep = keep if keep is not None else set()
        self._previous = None

    def _expired(self, signum: int, frame: object) -> None:
        """Name and kill every process the test started, then fail it. Killed here, before
        the exception unwinds: ``subprocess.run`` would kill only its own child and orphan
        the grandchildren (a sweep's pool workers), which no later check could find."""
        running = _started(set(), self.keep)
        message = (
            f"{self.name} exceeded its deadline of {self.seconds:g} s; still running: "
            f"{describe(running)}"
        )
        for pid in running:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        raise DeadlineError(message)

    def arm(self) -> None:
        self._previous = signal.signal(signal.SIGALRM, self._expired)
        signal.setitimer(signal.ITIMER_REAL, self.seconds)
        faulthandler.dump_traceback_later(self.seconds + HARD_MARGIN, exit=True, file=sys.stderr)

    def disarm(self) -> None:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        faulthandler.cancel_dump_traceback_later()
        if self._previous is not None:
            signal.signal(signal.SIGALRM, self._previous)


def _ancestors(pid: int, parents: dict[int, int]) -> set[int]:
    found = set()
    while pid in parents and pid not in found:
        found.add(pid)
        pid = parents[pid]
    return found


def _started(before: set[int], keep: set[int]) -> set[int]:
    """Descendants not in ``before`` and not under a process of ``keep``."""
    parents = _parents()
    return {p for p in descendants() - before if not _ancestors(p, parents) & keep}


def stop_leftovers(before: set[int], keep: set[int], wait: float = 5.0) -> set[int]:
    """Children started since ``before`` that are still running after ``wait`` s: killed, and
    returned (a test must not leave processes behind). Processes of ``keep`` (started by module
    or session fixtures) and their descendants live on."""

    deadline = time.monotonic() + wait
    while (running := _started(before, keep)) and time.monotonic() < deadline:
        time.sleep(0.1)
    for pid in running:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    return running

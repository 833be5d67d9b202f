"""The suite's own guard: a test past its deadline fails and takes its whole process tree down."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time

import pytest
from process_guard import Deadline, DeadlineError, _parents

#: s the child may take to start its own child on a loaded machine.
START_TIMEOUT = 60.0


def _alive(pid: int) -> bool:
    """Running, not a zombie waiting to be reaped (the guard's own view of /proc)."""
    return pid in _parents()


def test_a_deadline_kills_the_grandchildren_before_the_caller_kills_its_child(tmp_path) -> None:
    """``subprocess.run`` kills its own child when the deadline's exception passes through it;
    a grandchild (a pool worker) would be orphaned out of reach of every later check, so the
    deadline itself kills the tree first and names it."""
    pid_file = tmp_path / "grandchild.pid"
    script = (
        "import subprocess, sys, time\n"
        "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])\n"
        f"open({str(pid_file)!r}, 'w').write(str(p.pid))\n"
        "time.sleep(120)\n"
    )
    child = subprocess.Popen([sys.executable, "-c", script])
    grandchild = None
    try:
        give_up = time.monotonic() + START_TIMEOUT
        while not pid_file.exists() or not pid_file.read_text():
            assert time.monotonic() < give_up, "the child started no grandchild"
            time.sleep(0.05)
        grandchild = int(pid_file.read_text())
        deadline = Deadline(0.5, "inner test")
        deadline.arm()
        try:
            with pytest.raises(DeadlineError) as failure:
                try:  # what subprocess.run does with an exception raised while it waits
                    child.wait()
                except BaseException:
                    child.kill()
                    raise
        finally:
            deadline.disarm()
        assert f"pid {grandchild}:" in str(failure.value)
        give_up = time.monotonic() + 10.0
        while _alive(grandchild) and time.monotonic() < give_up:
            time.sleep(0.05)
        assert not _alive(grandchild), "the grandchild outlived the deadline, orphaned"
    finally:
        child.kill()
        child.wait()
        if grandchild is not None and _alive(grandchild):
            with contextlib.suppress(ProcessLookupError):
                os.kill(grandchild, signal.SIGKILL)

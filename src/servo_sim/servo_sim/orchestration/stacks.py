"""Where a node that did not exit is stuck: its native and Python stacks, written beside its log.

Attaching a debugger to a process is intrusive, so it happens only when asked
(``SERVO_SIM_NATIVE_STACKS=1``, which ``scripts/stress_runs.py --stacks`` sets) and only with the
tools found on ``PATH``: ``py-spy dump --native`` (Python frames with the C/C++ frames between
them) and ``gdb`` (every thread's native backtrace, also after Python finalization began).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

ENV = "SERVO_SIM_NATIVE_STACKS"
#: s one tool may take to attach and print (a loaded machine makes gdb slow).
TOOL_TIMEOUT = 30.0


def wanted() -> bool:
    """Whether stacks of a stuck node were asked for."""
    return os.environ.get(ENV) == "1"


def commands(pid: int) -> list[list[str]]:
    """The stack dumps to run on ``pid``, for the tools that are installed."""
    found = []
    if shutil.which("py-spy"):
        found.append(["py-spy", "dump", "--native", "--pid", str(pid)])
    if shutil.which("gdb"):
        found.append(["gdb", "-p", str(pid), "-batch", "-nx", "-ex", "thread apply all bt"])
    return found


def capture(pid: int, out: Path) -> Path | None:
    """Write the stacks of process ``pid`` to ``out`` (when wanted); the file, or None."""
    if not wanted():
        return None
    with open(out, "w") as file:
        tools = commands(pid)
        if not tools:
            file.write(f"{ENV}=1 but neither py-spy nor gdb is on PATH\n")
        for argv in tools:
            file.write(f"$ {' '.join(argv)}   (at monotonic {time.monotonic():.3f})\n")
            file.flush()
            try:
                done = subprocess.run(
                    argv, capture_output=True, text=True, timeout=TOOL_TIMEOUT,
                    stdin=subprocess.DEVNULL,
                )  # fmt: skip
                file.write(done.stdout + done.stderr + "\n")
            except (OSError, subprocess.TimeoutExpired) as err:
                file.write(f"failed: {err}\n")
    return out

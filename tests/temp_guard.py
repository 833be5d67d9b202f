"""The suite leaves the temp directory as it found it.

For the session, the temp directory of the tests and of every process they start (``TMPDIR``)
is a private directory inside the system one, removed at the end; after each test, anything
the test left in it fails that test, naming the entries (they are removed). pytest's own
``tmp_path`` directories stay where pytest keeps them (its last three runs, in the system temp
directory), and the ROS domain locks, which must be shared by every run on the machine, stay in
the system temp directory too (``SERVO_SIM_LOCK_DIR``).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

#: The machine's temp directory, also in pytest-xdist workers (started with TMPDIR set to the
#: controller's private directory): ``isolate`` exports it for them.
SYSTEM_TMP = Path(os.environ.get("SERVO_SIM_SYSTEM_TMP") or tempfile.gettempdir())


def isolate() -> Path:
    """Make a private temp directory the session's (and its children's) temp directory."""
    private = Path(tempfile.mkdtemp(prefix="servo_sim_tests_", dir=SYSTEM_TMP))
    os.environ.setdefault("SERVO_SIM_SYSTEM_TMP", str(SYSTEM_TMP))
    os.environ.setdefault("SERVO_SIM_LOCK_DIR", str(SYSTEM_TMP / "servo_sim_domains"))
    os.environ.setdefault("PYTEST_DEBUG_TEMPROOT", str(SYSTEM_TMP))
    os.environ["TMPDIR"] = str(private)
    tempfile.tempdir = None  # gettempdir() reads TMPDIR again
    return private


def entries(private: Path) -> set[str]:
    """What is in the private temp directory now."""
    return {p.name for p in private.iterdir()}


def remove_entries(private: Path, names: set[str]) -> None:
    """Remove what a test left behind."""
    for name in names:
        path = private / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


def finish(private: Path) -> None:
    """Remove the private temp directory and give the system one back."""
    shutil.rmtree(private, ignore_errors=True)
    os.environ["TMPDIR"] = str(SYSTEM_TMP)
    tempfile.tempdir = None

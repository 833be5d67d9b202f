"""Helpers shared by the benchmark sections: timing, machine description, experiment files."""

from __future__ import annotations

import contextlib
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "config" / "experiments"
BENCH_DIR = Path(__file__).resolve().parent


@dataclass
class Row:
    """One line of a section table; ``ratio`` is this project over (or against) the alternative."""

    scenario: str
    this: str
    alternative: str
    ratio: str
    accuracy: str

    def cells(self) -> list[str]:
        return [self.scenario, self.this, self.alternative, self.ratio, self.accuracy]


@dataclass
class Section:
    """What a section reports: a table, notes for the findings, and raw numbers for the JSON."""

    key: str
    title: str
    rows: list[Row] = field(default_factory=list)
    findings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    raw: dict[str, Any] = field(default_factory=dict)


def timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    """Wall time in s of one call of ``fn`` and its result."""
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def interleaved(fns: dict[str, Callable[[], Any]], repeats: int) -> dict[str, dict[str, Any]]:
    """Run each of ``fns`` ``repeats`` times, interleaved (a, b, a, b, ...).

    Returns name -> {"times": [...], "median": s, "result": last result}.
    """
    out: dict[str, dict[str, Any]] = {name: {"times": []} for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            dt, result = timed(fn)
            out[name]["times"].append(dt)
            out[name]["result"] = result
    for entry in out.values():
        entry["median"] = statistics.median(entry["times"])
    return out


def fmt_time(seconds: float) -> str:
    """A wall time with a unit that keeps 3 significant digits."""
    if seconds < 1e-3:
        return f"{seconds * 1e6:.3g} µs"
    if seconds < 1.0:
        return f"{seconds * 1e3:.3g} ms"
    return f"{seconds:.3g} s"


def machine() -> dict[str, Any]:
    """CPU model, cores, Python and the versions of the libraries measured."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions: dict[str, str] = {}
    for mod in ("numpy", "scipy", "control", "rosbags", "rclpy"):
        try:
            m = __import__(mod)
            versions[mod] = str(getattr(m, "__version__", "installed"))
        except Exception:
            versions[mod] = "missing"
    load = ""
    with contextlib.suppress(OSError):
        load = Path("/proc/loadavg").read_text().split()[0]
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "ros_distro": os.environ.get("ROS_DISTRO", "jazzy (rclpy from the venv)"),
        "rmw": os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp (default)"),
        "versions": versions,
        "load_average_1min_at_start": load,
        "git": _git_head(),
    }


def _git_head() -> str:
    try:
        return subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=False,
        ).stdout.strip()
    except OSError:
        return ""


def python() -> str:
    """The interpreter running the suite (child processes use the same)."""
    return sys.executable

"""Where a lockstep step's time goes, per node process and per message (BENCHMARKS.md section 3).

One run with every node's spin under cProfile (``SERVO_SIM_PROFILE``): per process and step, the
publish calls (rclpy's C ``publish``/``publish_raw``: Fast DDS's synchronous write to every
matched reader), the time blocked in the executor's wait (idle, or taking a message in C), and
the Python code of the node (this project's packages and rclpy's Python layer). cProfile slows
the Python part, so its numbers are upper bounds; the C calls are timed as they run.
"""

from __future__ import annotations

import os
import pstats
import tempfile
from pathlib import Path
from typing import Any

from bench.ros_common import ros_run
from motor_sim.ros.node_main import PROFILE_VARIABLE

#: cProfile's names of rclpy's C calls that publish, and that wait for work (wait sets).
PUBLISH = ("publish", "publish_raw")
WAIT = ("spin_once", "wait", "sleep")
_PYTHON_DIRS = (f"{os.sep}src{os.sep}", f"{os.sep}rclpy{os.sep}")


def _split(stats: pstats.Stats) -> dict[str, float]:
    """Seconds (own time) in publish calls, waits and Python code, and publish call count."""
    out = {"publish_s": 0.0, "publishes": 0, "wait_s": 0.0, "python_s": 0.0}
    for (file, _, func), (_, calls, own, _, _) in stats.stats.items():  # type: ignore[attr-defined]
        builtin = file == "~"
        name = func.rsplit(".", 1)[-1].rstrip(">").split(" ")[-1] if builtin else func
        if builtin and name in PUBLISH:
            out["publish_s"] += own
            out["publishes"] += calls
        elif builtin and name in WAIT:
            out["wait_s"] += own
        elif any(d in file for d in _PYTHON_DIRS):
            out["python_s"] += own
    return out


def profiled_run(exp: Any, kind: str, duration: float) -> dict[str, Any]:
    """``ros_run`` with every node profiled; per node: µs per step in each part, publishes per
    step and µs per publish, plus the run's own numbers."""
    with tempfile.TemporaryDirectory(prefix="servo_prof_") as tmp:
        saved = os.environ.get(PROFILE_VARIABLE)
        os.environ[PROFILE_VARIABLE] = tmp
        try:
            result = ros_run(exp, kind, duration)
        finally:
            if saved is None:
                os.environ.pop(PROFILE_VARIABLE, None)
            else:
                os.environ[PROFILE_VARIABLE] = saved
        steps = result["steps"] or 1
        nodes = {}
        for prof in sorted(Path(tmp).glob("*.prof")):
            part = _split(pstats.Stats(str(prof)))
            nodes[prof.stem] = {
                "publish_us_per_step": 1e6 * part["publish_s"] / steps,
                "publishes_per_step": part["publishes"] / steps,
                "us_per_publish": 1e6 * part["publish_s"] / max(part["publishes"], 1),
                "wait_us_per_step": 1e6 * part["wait_s"] / steps,
                "python_us_per_step": 1e6 * part["python_s"] / steps,
            }
    result["profile"] = nodes
    return result

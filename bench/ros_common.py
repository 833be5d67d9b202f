"""Helpers of the ROS sections: isolated child environments, helper processes, run watching."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from bench.common import ROOT, python
from servo_sim.experiment import Experiment
from servo_sim.orchestration.domains import reserve_domain
from servo_sim.sim.batch import variant

#: Removed from the children's environment: the suite pins BLAS threads for its own process,
#: the nodes run as they are deployed.
_SUITE_ONLY = ("OPENBLAS_NUM_THREADS",)


@contextlib.contextmanager
def executor_env(kind: str) -> Iterator[None]:
    """``SERVO_SIM_EXECUTOR=kind`` (and no suite-only variables) for children started inside."""
    saved = {k: os.environ.get(k) for k in ("SERVO_SIM_EXECUTOR", *_SUITE_ONLY)}
    os.environ["SERVO_SIM_EXECUTOR"] = kind
    for k in _SUITE_ONLY:
        os.environ.pop(k, None)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def helper(mode: str, env: dict[str, str], *args: str) -> subprocess.Popen:
    """Start ``python -m bench.ros_helpers mode args`` in the repository root."""
    return subprocess.Popen(
        [python(), "-m", "bench.ros_helpers", mode, *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def result_line(proc: subprocess.Popen, timeout: float) -> dict[str, Any]:
    """Wait for ``proc`` and return its last JSON line (raises with its stderr on failure)."""
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise RuntimeError(f"helper timed out: {err[-500:]}") from None
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"helper failed ({proc.returncode}): {err[-800:]}")
    return json.loads(lines[-1])


def pingpong(kind: str, n: int) -> dict[str, Any]:
    """Bare round trips between two processes in a domain of their own."""
    with executor_env(kind), reserve_domain() as domain:
        env = domain.environment()
        pong = helper("pong", env)
        try:
            res = result_line(helper("ping", env, "--n", str(n)), timeout=120.0)
        finally:
            with contextlib.suppress(Exception):
                result_line(pong, timeout=10.0)
        res["domain_id"] = domain.domain_id
        return res


_TICK = os.sysconf("SC_CLK_TCK")
_NODE_PACKAGES = ("motor_sim.", "controllers.", "servo_sim.")


def children_cpu() -> dict[int, tuple[str, float]]:
    """pid -> (node module's last part, CPU s used so far) of this process's child nodes."""
    me, out = os.getpid(), {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                stat = f.read()
            fields = stat[stat.rindex(")") + 2 :].split()
            if int(fields[1]) != me:
                continue
            with open(f"/proc/{entry}/cmdline") as f:
                argv = f.read().split("\0")
        except (OSError, ValueError):
            continue  # exited meanwhile
        module = next((a for a in argv if a.startswith(_NODE_PACKAGES)), "")
        if module:
            cpu = (int(fields[11]) + int(fields[12])) / _TICK  # utime + stime
            out[int(entry)] = (module.rsplit(".", 1)[-1], cpu)
    return out


class ProgressWatcher:
    """Polls DIR/logs/motor_sim.stdout and timestamps each progress line as it appears; with
    each new line it also samples the CPU time of the run's node processes."""

    def __init__(self, out: Path) -> None:
        self.path = out / "logs" / "motor_sim.stdout"
        self.points: list[tuple[float, int]] = []
        self.cpu: list[tuple[int, dict[int, tuple[str, float]]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)

    def __enter__(self) -> ProgressWatcher:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _poll(self) -> None:
        handle = None
        buf = ""
        self._sampled = 0.0
        while not self._stop.is_set():
            if handle is None:
                with contextlib.suppress(OSError):
                    handle = open(self.path)  # noqa: SIM115 - closed below
            if handle is not None:
                chunk = handle.read()
                now = time.perf_counter()
                if chunk:
                    buf += chunk
                    *lines, buf = buf.split("\n")
                    for line in lines:
                        if '"progress"' in line:
                            with contextlib.suppress(ValueError, KeyError):
                                self.points.append((now, int(json.loads(line)["step"])))
                    if lines and self.points and now - self._sampled > 0.2:
                        self.cpu.append((self.points[-1][1], children_cpu()))
                        self._sampled = now
            time.sleep(0.005)
        if handle is not None:
            handle.close()

    def cpu_per_step(self) -> dict[str, float]:
        """µs of CPU per step of each node process, from the 20 % to the last sample at which
        every node still ran (start-up and shutdown excluded)."""
        if not self.cpu:
            return {}
        width = max(len(sample) for _, sample in self.cpu)
        full = [(step, sample) for step, sample in self.cpu if len(sample) == width]
        if len(full) < 3:
            return {}
        (s0, a), (s1, b) = full[len(full) // 5], full[-1]
        if s1 <= s0:
            return {}
        return {name: 1e6 * (cpu - a[pid][1]) / (s1 - s0)
                for pid, (name, cpu) in b.items() if pid in a}  # fmt: skip

    def rate(self) -> dict[str, float]:
        """Steps per second between the first and the last progress line seen."""
        if len(self.points) < 2:
            return {"steps_per_s": float("nan"), "steps": 0, "seconds": 0.0}
        (t0, s0), (t1, s1) = self.points[0], self.points[-1]
        return {"steps_per_s": (s1 - s0) / (t1 - t0), "steps": s1 - s0, "seconds": t1 - t0}


def ros_run(
    exp: Experiment, kind: str, duration: float, _domain_id: int | None = None, **plant: Any
) -> dict[str, Any]:
    """``run_experiment`` of ``exp`` trimmed to ``duration`` (and ``plant`` settings); the
    progress rate and run.json times. ``_domain_id``: run in that (free) domain."""
    from servo_sim.orchestration.ros_run import run_experiment

    e = variant(exp, plant={"duration": duration, **plant})
    with tempfile.TemporaryDirectory(prefix="servo_bench_") as tmp:
        out = Path(tmp) / "run"
        with executor_env(kind), ProgressWatcher(out) as watcher:
            t0 = time.perf_counter()
            result = run_experiment(
                e, out, progress=False, wall_timeout=300.0, domain_id=_domain_id
            )
            wall = time.perf_counter() - t0
        summary = result.summary
        res = {
            "executor": kind,
            "duration": duration,
            "steps": summary.get("steps"),
            "wall_time": wall,
            "run_json_wall_time": summary.get("wall_time"),
            "command_timeouts": summary.get("command_timeouts"),
            "recording_complete": summary.get("recording_complete"),
            "late_steps": summary.get("late_steps"),
            "wake_jitter_us": summary.get("wake_jitter_us"),
            **watcher.rate(),
            "cpu_us_per_step": watcher.cpu_per_step(),
        }
        res["real_time_factor"] = res["steps_per_s"] * e.plant_settings.period
        return res

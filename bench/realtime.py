"""Section 4: realtime mode (wall-clock timer in the plant): rate, jitter, state-to-command latency.

A probe process subscribes to /motor/state and /motor/voltage_command and timestamps every
arrival with ``time.perf_counter``; jitter is the deviation of the arrival intervals from the
period, latency the command's arrival after the state of the same stamp (both at the probe).
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import EXPERIMENTS, Row, Section
from bench.ros_common import executor_env, helper, result_line, ros_run
from motor_sim.scheduling import fifo_permitted
from servo_sim.experiment import load_experiment
from servo_sim.orchestration.domains import DomainReservation, reserve_domain
from servo_sim.orchestration.ros_run import RunError


def _stats(states: list, commands: list, period: float) -> dict[str, float]:
    if len(states) < 3:
        raise RuntimeError(f"the probe received {len(states)} states")
    t = np.array([w for _, w in states])
    n = len(t)
    t = t[n // 10 :]  # drop the first 10% (start-up)
    dt = np.diff(t)
    jitter = np.abs(dt - period)
    by_stamp = dict(states)
    lat = np.array([w - by_stamp[s] for s, w in commands if s in by_stamp])
    lat = lat[len(lat) // 10 :]
    pct = np.percentile
    return {
        "received": n,
        "rate_hz": (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 else float("nan"),
        "jitter_p50_s": float(pct(jitter, 50)),
        "jitter_p99_s": float(pct(jitter, 99)),
        "jitter_max_s": float(jitter.max()),
        "latency_p50_s": float(pct(lat, 50)) if len(lat) else float("nan"),
        "latency_p99_s": float(pct(lat, 99)) if len(lat) else float("nan"),
        "latency_max_s": float(lat.max()) if len(lat) else float("nan"),
    }


def run(quick: bool) -> Section:
    sec = Section("realtime", "4. Realtime mode (plant on a wall-clock timer)")
    exp = load_experiment(EXPERIMENTS / "arsmc_motor_1khz.yaml")
    duration = 1.0 if quick else 3.0
    fifo = FIFO_PRIORITY if fifo_permitted() else 0
    for rate, priority in ((1000, 0), (2000, 0), *(((1000, fifo), (2000, fifo)) if fifo else ())):
        key = f"{rate}Hz" + (f"_fifo{priority}" if priority else "")
        label = f"arsmc_motor realtime {rate} Hz, {duration:g} s" + (
            f", SCHED_FIFO {priority} (plant and probe)" if priority else ""
        )
        try:
            _one(sec, exp, rate, duration, priority, key, label)
        except Exception as err:
            sec.raw[key] = {"error": f"{type(err).__name__}: {err}"[:400]}
            sec.rows.append(Row(label, "failed", "—", "—",
                                f"{type(err).__name__}: {err}"[:200]))  # fmt: skip
    for priority in (0, *((fifo,) if fifo else ())):
        _plant_alone(sec, exp, duration, priority, 1 if quick else 3)
    for priority in (0, *((fifo,) if fifo else ())):
        _floor(sec, duration, priority)
    if not fifo:
        sec.notes.append("SCHED_FIFO is not permitted here, so only the normal scheduler ran.")
    sec.notes.append(
        "Jitter = |interval between consecutive /motor/state arrivals at the probe - period|, "
        "first 10% dropped; it includes the probe's own scheduling (a Python process on the "
        "same 2 cores), so it is an upper bound of the plant timer's jitter."
    )
    return sec


FIFO_PRIORITY = 80


def _plant_alone(sec: Section, exp, duration: float, priority: int, repeats: int) -> None:
    """The plant's own step wake-up jitter at 1 kHz in runs without the probe: the number with
    the probe's cost out of it (the median run by p99)."""
    runs = []
    for _ in range(repeats):
        try:
            runs.append(ros_run(exp, "events", duration, timing_mode="realtime", period=1e-3,
                                realtime_priority=priority))  # fmt: skip
        except RunError as err:
            sec.rows.append(Row(f"plant alone, priority {priority}", "failed", "—", "—",
                                str(err)[:200]))  # fmt: skip
            return
    runs = [r for r in runs if r.get("wake_jitter_us")]
    if not runs:
        return
    runs.sort(key=lambda r: r["wake_jitter_us"]["p99"])
    r = runs[len(runs) // 2]
    j = r["wake_jitter_us"]
    key = "plant_alone" + (f"_fifo{priority}" if priority else "")
    sec.raw[key] = {"median_run": r, "p99_us": [x["wake_jitter_us"]["p99"] for x in runs]}
    ok = j["p99"] <= 200.0
    sec.rows.append(Row(
        f"arsmc_motor realtime 1000 Hz, {duration:g} s, no probe: the plant's own wake-up "
        "jitter" + (f", SCHED_FIFO {priority} (DDS threads {priority - 1})" if priority
                    else ", normal scheduler"),
        f"jitter p50/p99/max {j['p50']:.0f}/{j['p99']:.0f}/{j['max']:.0f} µs, late steps "
        f"{r['late_steps']}",
        "period 1000 µs (p99 target <= 200 µs)",
        f"p99 = {j['p99'] / 1000:.0%} of period ({'met' if ok else 'missed'})",
        f"median of {len(runs)} runs by p99 (p99 of each: "
        f"{', '.join(f'{x:.0f}' for x in sec.raw[key]['p99_us'])} µs)",
    ))  # fmt: skip
_FLOOR = """
import json, sys
from motor_sim import realtime_loop as rl
prepared = rl.prepare(priority=int(sys.argv[1]), cpu=int(sys.argv[2]))
wake = rl.idle_loop(1e-3, int(sys.argv[3]))
print(json.dumps({"jitter_us": rl.jitter_us(wake[len(wake) // 10:], 1e-3),
                  "fifo": prepared.fifo_priority, "cpu": prepared.cpu,
                  "memory_locked": prepared.memory_locked, "refused": prepared.refused}))
"""


def _floor(sec: Section, duration: float, priority: int) -> None:
    """The idle loop's own jitter at 1 kHz on one CPU: the floor any loop here starts from."""
    import subprocess
    import sys

    cpu = max(os.sched_getaffinity(0))
    done = subprocess.run([sys.executable, "-c", _FLOOR, str(priority), str(cpu),
                           str(int(duration * 1000))], capture_output=True, text=True,
                          check=False, timeout=60)  # fmt: skip
    key = "floor" + (f"_fifo{priority}" if priority else "")
    try:
        r = json.loads(done.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        sec.rows.append(Row(f"idle loop floor, {key}", "failed", "—", "—", done.stderr[-200:]))
        return
    sec.raw[key] = r
    j = r["jitter_us"]
    sec.rows.append(Row(
        f"idle loop floor: sleep then spin the last 200 µs, 1000 Hz, {duration:g} s, CPU {cpu}"
        + (f", SCHED_FIFO {priority}" if priority else ", normal scheduler"),
        f"jitter p50/p99/max {j['p50']:.0f}/{j['p99']:.0f}/{j['max']:.0f} µs",
        "period 1000 µs (p99 target <= 200 µs)",
        f"p99 = {j['p99'] / 1000:.0%} of period",
        f"no ROS, no work: this machine's floor (memory locked {r['memory_locked']}, "
        f"GC off; refused: {', '.join(r['refused']) or 'nothing'})",
    ))  # fmt: skip


def _one(
    sec: Section, exp, rate: int, duration: float, priority: int, key: str, label: str
) -> None:
    period = 1.0 / rate
    with reserve_domain() as domain:
        domain_id = domain.domain_id
    with tempfile.TemporaryDirectory(prefix="servo_probe_") as tmp, executor_env("events"):
        out = Path(tmp) / "probe.json"
        env = reserve_env(domain_id)
        ready = Path(tmp) / "ready"
        probe = helper("probe", env, "--out", str(out), "--idle", "2.0", "--limit",
                       str(duration + 25.0), "--ready", str(ready),
                       "--priority", str(priority))  # fmt: skip
        deadline = time.monotonic() + 30.0
        while not ready.exists() and time.monotonic() < deadline and probe.poll() is None:
            time.sleep(0.05)
        try:
            run_info = ros_run(exp, "events", duration, timing_mode="realtime",
                               period=period, realtime_priority=priority,
                               _domain_id=domain_id)  # fmt: skip
        except RunError as err:  # the probe's data still tell the timing story
            run_info = {"failure": str(err)[:400]}
        result_line(probe, timeout=60.0)
        data = json.loads(out.read_text())
    st = _stats(data["states"], data["commands"], period)
    st["run"] = run_info
    sec.raw[key] = st
    ok = st["jitter_p99_s"] <= 0.2 * period
    failure = run_info.get("failure")
    if failure:
        sec.findings.append(f"{label}: run failed: {failure.split(': [')[0]}")
    sec.rows.append(
        Row(label,
            f"{st['rate_hz']:.0f} Hz achieved; jitter p50/p99/max "
            f"{st['jitter_p50_s'] * 1e6:.0f}/{st['jitter_p99_s'] * 1e6:.0f}/"
            f"{st['jitter_max_s'] * 1e6:.0f} µs",
            f"period {period * 1e6:.0f} µs (p99 target <= {0.2 * period * 1e6:.0f} µs)",
            f"p99 = {st['jitter_p99_s'] / period:.0%} of period ({'met' if ok else 'missed'})",
            f"state→command latency p50/p99/max {st['latency_p50_s'] * 1e6:.0f}/"
            f"{st['latency_p99_s'] * 1e6:.0f}/{st['latency_max_s'] * 1e6:.0f} µs"
            + _plant_own(run_info)
            + (f"; RUN FAILED: {failure.split(' [')[0]}" if failure else ""))
    )  # fmt: skip


def _plant_own(run_info: dict) -> str:
    """The plant's own step wake-up jitter and late steps (no probe in it), when reported."""
    j = run_info.get("wake_jitter_us") or {}
    if not j:
        return ""
    return (f"; plant's own wake-up jitter p50/p99/max {j['p50']:.0f}/{j['p99']:.0f}/"
            f"{j['max']:.0f} µs, late steps {run_info.get('late_steps')}")  # fmt: skip


def reserve_env(domain_id: int) -> dict[str, str]:
    """The environment of a run in ``domain_id`` (as run_experiment gives its nodes)."""
    return DomainReservation(domain_id, None).environment()

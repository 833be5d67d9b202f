#!/usr/bin/env python3
"""Soak: a bounded lockstep run of at least 1e6 steps through ROS, with memory sampled.

Runs the open-loop inertia model (the fewest messages per step) for STEPS steps with
``servo-sim run``, samples the resident memory of every node every few seconds from /proc,
and checks that the bag holds every step. Writes bench/soak.json; BENCHMARKS.md quotes it.
Usage: scripts/soak.py [--steps N] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SERVO_SIM = Path(sys.executable).parent / "servo-sim"


def rss_kib(pid: int) -> int | None:
    """Resident set size of a process in KiB (None once it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def node_pids(out: Path) -> dict[str, int]:
    """Node name -> pid of the run's node processes (found by their parameter files)."""
    found = {}
    for name in ("motor_sim", "voltage_source", "recorder"):
        result = subprocess.run(["pgrep", "-f", str(out / "params" / f"{name}.yaml")],
                                capture_output=True, text=True)
        pids = [int(p) for p in result.stdout.split()]
        if pids:
            found[name] = max(pids)
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--out", type=Path, default=Path(tempfile.mkdtemp(prefix="soak-")) / "run")
    parser.add_argument("--json", type=Path, default=ROOT / "bench" / "soak.json")
    args = parser.parse_args()
    period = 0.001
    exp = args.out.parent / "soak.yaml"
    exp.write_text(f"""
name: soak
model: {ROOT / 'config/models/inertia.yaml'}
duration: {args.steps * period}
plant: {{period: {period}, saturation_enabled: false}}
source:
  voltage: {{type: sine, amplitude: 2.0, frequency: 0.5}}
""")
    started = time.time()
    proc = subprocess.Popen([str(SERVO_SIM), "run", str(exp), "--out", str(args.out),
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    samples: list[dict] = []
    pids: dict[str, int] = {}
    while proc.poll() is None:
        time.sleep(5.0)
        pids = pids or node_pids(args.out)
        sample = {"t_wall": round(time.time() - started, 1)}
        for name, pid in pids.items():
            sample[name] = rss_kib(pid)
        samples.append(sample)
    _, stderr = proc.communicate()
    wall = time.time() - started
    info = json.loads((args.out / "run.json").read_text())
    sys.path.insert(0, str(ROOT / "src" / "servo_sim"))
    from servo_sim.recording.bag_reader import read_bag

    run = read_bag(args.out / "bag")
    states = len(run["/joint_states"])
    live = [s for s in samples if all(s.get(n) for n in pids)]
    settled = live[len(live) // 10:] if len(live) > 10 else live
    growth = {n: (settled[-1][n] - settled[0][n]) if settled else None for n in pids}
    result = {
        "steps": info["steps"], "exit_code": proc.returncode, "wall_time_s": round(wall, 1),
        "steps_per_s": round(info["steps"] / max(info["wall_time"], 1e-9), 1),
        "joint_states_in_bag": states, "every_step_recorded": states == info["steps"] + 1,
        "recording_complete": info["recording_complete"],
        "rss_kib_first": {n: settled[0][n] for n in pids} if settled else {},
        "rss_kib_last": {n: settled[-1][n] for n in pids} if settled else {},
        "rss_growth_kib_after_first_10_percent": growth,
        "bag_bytes": sum(f.stat().st_size for f in (args.out / "bag").iterdir()),
        "samples": samples,
        "stderr_tail": stderr.strip().splitlines()[-3:],
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    summary = {k: v for k, v in result.items() if k != "samples"}
    print(json.dumps(summary, indent=2))
    return 0 if result["every_step_recorded"] and proc.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())

"""Start and finish short ROS runs many times in a row and check that every node exits on time.

A node that finished its work but does not exit is the failure this looks for (``make demo``
once hung in a node's shutdown): after each run, ``run.json`` lists the nodes the run had to stop
(``stopped_after_finish``) and how long each took to exit after the plant finished. Run it beside
a CPU hog (``--hog``) to give the races room::

    .venv/bin/python scripts/stress_runs.py --runs 50 --sweeps 3 --hog

The output of a run in which a node had to be stopped (its logs, with the node's stacks) is
kept and its path printed; ``--stacks`` also takes the stuck node's native stacks (py-spy, gdb)
before it is signalled.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "config" / "experiments"
SHORT_RUN = """\
name: stress_ten_steps
parameters: {params}
duration: 0.01
reference:
  quantity: omega
  profile: {{type: step, final: 1.0, start_time: 0.0}}
controllers:
  - type: pid
    gains: {{kp: 1.0, ki: 100.0, kd: 0.01, derivative_time_constant: 0.001, feedback: tach_voltage}}
"""

#: Keeps a core busy until its parent is gone (also when the parent is killed: no orphan hog).
HOG = "import os\nparent = os.getppid()\nwhile os.getppid() == parent:\n    pass"

def _run(
    experiment: Path, out: Path, timeout: float, env: dict[str, str]
) -> tuple[float, list[dict], str]:
    """One ``servo-sim run``; wall time, the run directories' run.json and any failure text."""
    started = time.monotonic()
    argv = [sys.executable, "-m", "servo_sim.cli", "run", str(experiment), "--out", str(out),
            "--overwrite", "--no-progress", "--timeout", str(timeout)]
    try:
        done = subprocess.run(
            argv, capture_output=True, text=True, timeout=timeout + 30, env=env
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return time.monotonic() - started, [], f"servo-sim run did not end within {timeout + 30} s"
    wall = time.monotonic() - started
    runs = [json.loads(p.read_text()) for p in sorted(out.rglob("run.json"))]
    failure = ""
    if done.returncode != 0:
        failure = f"exit {done.returncode}: {done.stderr.strip()[-400:]}"
    return wall, runs, failure


def _keep(run: Path, keep: Path | None) -> Path:
    """Copy a run's output (logs, run.json, stacks; not the bag) out of the temporary directory."""
    root = keep if keep is not None else Path(tempfile.mkdtemp(prefix="servo_sim_stress_kept_"))
    dest = root / run.name
    shutil.copytree(run, dest, ignore=shutil.ignore_patterns("*.mcap"), dirs_exist_ok=True)
    return dest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50, help="ten-step runs (default 50)")
    parser.add_argument("--sweeps", type=int, default=3, help="Fig 10 sweeps (default 3)")
    parser.add_argument("--hog", action="store_true", help="keep one core busy meanwhile")
    parser.add_argument("--timeout", type=float, default=120.0, help="s per run before failing")
    parser.add_argument("--stacks", action="store_true",
                        help="take a stuck node's native stacks (py-spy, gdb on PATH)")
    parser.add_argument("--keep", type=Path, default=None,
                        help="where to keep runs with a stuck node (default: a new tmp dir)")
    args = parser.parse_args(argv)
    env = dict(os.environ, SERVO_SIM_NATIVE_STACKS="1" if args.stacks else "0")
    hog = subprocess.Popen([sys.executable, "-c", HOG]) if args.hog else None
    problems: list[str] = []
    slowest: dict[str, float] = {}
    try:
        with tempfile.TemporaryDirectory(prefix="servo_sim_stress_") as tmp:
            short = Path(tmp) / "short.yaml"
            short.write_text(SHORT_RUN.format(params=ROOT / "config" / "motor_sim.yaml"))
            jobs = [(short, f"short_{i}") for i in range(args.runs)] + [
                (EXPERIMENTS / "pid_speed_ki_sweep.yaml", f"sweep_{i}") for i in range(args.sweeps)
            ]
            for i, (experiment, name) in enumerate(jobs):
                wall, runs, failure = _run(experiment, Path(tmp) / name, args.timeout, env)
                stopped = [s for r in runs for s in r.get("stopped_after_finish", [])]
                for r in runs:
                    for node, dt in r.get("exit_after_finish_s", {}).items():
                        slowest[node] = max(slowest.get(node, 0.0), dt)
                status = failure or ("stopped: " + ", ".join(
                    f"{s['node']} ({s['signal']})" for s in stopped) if stopped else "ok")
                print(f"{i + 1:3d}/{len(jobs)} {name:10s} {wall:6.1f} s  {status}", flush=True)
                if failure or stopped:
                    kept = _keep(Path(tmp) / name, args.keep)
                    problems.append(f"{name}: {status} (kept in {kept})")
                    print(f"    kept in {kept}", flush=True)
                    for s in stopped:  # where it hung: its log ends with its stacks
                        for log in kept.rglob(f"logs/{s['node']}.log"):
                            print("    " + "\n    ".join(log.read_text().splitlines()[-40:]))
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    print("slowest exit after the plant finished: " + ", ".join(
        f"{n} {dt:.2f} s" for n, dt in sorted(slowest.items())))
    print(f"{len(problems)} of {len(jobs)} runs had a node that did not exit on its own")
    for p in problems:
        print("  " + p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

"""Section 0: what a user runs, end to end, against a naive loop written here independently.

"This project" is the wall time of the full command in a child process (``servo-sim run FILE
--in-process``, ``servo-sim run FILE`` through ROS, ``servo-sim reproduce``): start-up, loop,
recording, summary and metrics. The naive loop is what one would write by hand: the model's
hand-written ODE (``motor_sim.ode``, with ``np.sign`` for Coulomb friction), one ``solve_ivp``
RK45 call per control period (rtol 1e-8) with the command held, the same law class, nothing
recorded; it is timed in this process, so its imports and start-up are not counted.
"""

from __future__ import annotations

import math
import os
import resource
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from bench.common import EXPERIMENTS, ROOT, Row, Section, fmt_time, python
from controllers.base import Measurement
from controllers.registry import make_law
from motor_sim import models
from motor_sim.plant_settings import build_plant
from servo_sim.experiment import Experiment, load_experiments
from servo_sim.recording.bag_reader import read_bag
from servo_sim.tools.parallel import workers as parallel_workers

#: The experiment files of `servo-sim reproduce` (its open-loop ODE variant is the same file).
FILES = (
    "open_loop_step",
    "pid_speed_ki_sweep",
    "smc_general",
    "arsmc_general",
    "arsmc_motor",
    "arsmc_motor_1khz",
)
#: Issue 14's targets for the 10 s Figs 17/18 drive at 1 kHz: in-process wall (s), ROS RTF.
TARGET_1KHZ = {"in_process_s": 1.0, "ros_rtf": 1.5}
TARGETED = frozenset({"arsmc_motor_1khz"})
RTOL = 1e-8


def naive_loop(exp: Experiment) -> np.ndarray:
    """Angles of the naive closed loop at every step (see the module docstring)."""
    plant = build_plant(exp.plant_settings)  # only for the initial state and voltage limit
    eqs = models.equations(exp.plant_settings.model_file, exp.plant_settings.model_values, "ode")
    x = plant.x.copy()
    vmax = plant.voltage_max
    period = plant.period
    theta_row = eqs.C[eqs.output_index("theta")]
    omega_row = eqs.C[eqs.output_index("omega")]
    has_tach = "tach_voltage" in eqs.output_names
    tach_row = eqs.C[eqs.output_index("tach_voltage")] if has_tach else None
    spec = next((c for c in exp.controllers if c.node == exp.active), None)
    law = make_law(spec.kind, spec.gains) if spec else None
    reference = exp.reference.generator() if exp.reference is not None else None
    i_v, i_l = eqs.input_index("voltage"), eqs.input_index("load_torque")
    atol = RTOL * np.maximum(1.0, np.abs(x))
    thetas = np.empty(exp.steps + 1)
    for k in range(exp.steps + 1):
        t = k * period
        theta, omega = float(theta_row @ x), float(omega_row @ x)
        thetas[k] = theta
        if k == exp.steps:
            break
        if law is None:
            command = exp.voltage_profile(t).value
        else:
            tach = float(tach_row @ x) if tach_row is not None else math.nan
            command = law.update(t, Measurement(theta, omega, tach), reference(t))
        u = np.zeros(len(eqs.input_names))
        u[i_v] = min(max(command, -vmax), vmax) if math.isfinite(command) else 0.0
        u[i_l] = 0.0

        def f(_t: float, z: np.ndarray, u: np.ndarray = u) -> np.ndarray:
            return eqs.derivative(z, u)

        x = solve_ivp(f, (0.0, period), x, method="RK45", rtol=RTOL, atol=atol).y[:, -1]
    return thetas


#: CPU seconds (user + sys) of the last :func:`_command`, its children included.
LAST_CPU: list[float] = [math.nan]


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _command(args: list[str], env: dict[str, str]) -> float:
    """Wall time of ``servo-sim ARGS`` in a child process (its CPU time in LAST_CPU); raises if
    it fails."""
    cpu0 = _children_cpu()
    t0 = time.perf_counter()
    done = subprocess.run(
        [python(), "-m", "servo_sim.cli", *args], env=env, capture_output=True, text=True,
        check=False, timeout=900,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    LAST_CPU[0] = _children_cpu() - cpu0
    if done.returncode != 0:
        raise RuntimeError(f"servo-sim {' '.join(args)}: exit {done.returncode}: "
                           f"{done.stderr.strip()[-300:]}")  # fmt: skip
    return wall


def _load() -> float:
    """The 1-minute load average now (the machine is shared: it explains wall over CPU)."""
    return os.getloadavg()[0]


def _user_env(tmp: Path) -> dict[str, str]:
    """The children's environment: one BLAS thread, and compiled bytecode kept (in ``tmp``) as
    a user's second run finds it, even where ``PYTHONDONTWRITEBYTECODE`` is set."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONPYCACHEPREFIX": str(tmp / "pyc")}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _theta_error(out: Path, exps: list[Experiment], naive: list[np.ndarray]) -> float:
    """max |θ| difference between the in-process run's bag(s) and the naive loop."""
    worst = 0.0
    for exp, ref in zip(exps, naive, strict=True):
        bag = (out / exp.variant if len(exps) > 1 else out) / "bag"
        theta = read_bag(bag).series["/joint_states"]["position"]
        worst = max(worst, float(np.max(np.abs(theta - ref))))
    return worst


def _import_seconds(args: list[str], env: dict[str, str]) -> float:
    """Seconds of top-level imports of ``python -X importtime ARGS`` (nested ones included)."""
    done = subprocess.run(
        [python(), "-X", "importtime", *args], env=env, capture_output=True, text=True,
        check=False, timeout=300,
    )  # fmt: skip
    total = 0
    for line in done.stderr.splitlines():
        parts = line.split("|")
        top = len(parts) == 3 and parts[2].startswith(" ") and not parts[2].startswith("  ")
        if line.startswith("import time:") and top and parts[1].strip().isdigit():
            total += int(parts[1])
    return total * 1e-6


def run(quick: bool) -> Section:
    sec = Section("end_to_end", "0. End to end: the commands users run vs a naive solve_ivp loop")
    files = FILES[:1] if quick else FILES
    repeats = 1 if quick else 3
    tmp = Path(tempfile.mkdtemp(prefix="bench_e2e_"))
    env = _user_env(tmp)
    raw: dict[str, Any] = {}
    try:
        for name in files:
            path = EXPERIMENTS / f"{name}.yaml"
            exps = load_experiments(path)
            sim = sum(e.duration for e in exps)
            out = tmp / name
            args = ["run", str(path), "--in-process", "--out", str(out), "--overwrite",
                    "--no-progress"]  # fmt: skip
            _command(args, env)  # warm the model cache, as a user's second run finds it
            load = _load()
            # Interleaved pairs (the command, then the naive loop): the host's speed drifts
            # over minutes here, and a pair's ratio sees both at the same moment.
            walls, cpus, naive_walls, naive_cpus, ratios = [], [], [], [], []
            for _ in range(repeats):
                walls.append(_command(args, env))
                cpus.append(LAST_CPU[0])
                t0, c0 = time.perf_counter(), time.process_time()
                naive = [naive_loop(e) for e in exps]
                naive_walls.append(time.perf_counter() - t0)
                naive_cpus.append(time.process_time() - c0)
                ratios.append(naive_walls[-1] / walls[-1])
            t_in, cpu_in = float(np.median(walls)), float(np.median(cpus))
            t_naive, cpu_naive = float(np.median(naive_walls)), float(np.median(naive_cpus))
            ratio = float(np.median(ratios))
            err = _theta_error(out, exps, naive)
            ros_out = tmp / f"{name}_ros"
            ros_args = ["run", str(path), "--out", str(ros_out), "--overwrite", "--no-progress"]
            # The 1 kHz drive's ROS run is a target: the median of the repeats, the others once.
            ros_walls = [_command(ros_args, env) for _ in range(repeats if name in TARGETED else 1)]
            t_ros = float(np.median(ros_walls))
            label = f"{name} ({len(exps)} runs, " if len(exps) > 1 else f"{name} ("
            targets = ""
            if name in TARGETED:
                met_in = t_in <= TARGET_1KHZ["in_process_s"]
                met_ros = sim / t_ros >= TARGET_1KHZ["ros_rtf"]
                targets = (
                    f"; in-process <= {TARGET_1KHZ['in_process_s']:g} s: "
                    f"{'met' if met_in else 'missed'}; ROS >= {TARGET_1KHZ['ros_rtf']:g}x real "
                    f"time: {'met' if met_ros else 'missed'} (RTF of the {len(ros_walls)} ROS "
                    f"runs: {', '.join(f'{sim / w:.2f}' for w in ros_walls)})"
                )
            sec.rows.append(Row(
                f"{label}{sim:g} s simulated)",
                f"in-process {fmt_time(t_in)} (CPU {fmt_time(cpu_in)}, RTF {sim / t_in:.1f}); "
                f"through ROS {fmt_time(t_ros)} (RTF {sim / t_ros:.2f})",
                f"naive loop {fmt_time(t_naive)} (CPU {fmt_time(cpu_naive)})",
                f"in-process {ratio:.1f}x faster than naive (median of {repeats} interleaved "
                f"pairs: {', '.join(f'{r:.1f}' for r in ratios)}; CPU {cpu_naive / cpu_in:.1f}x); "
                f"ROS {t_naive / t_ros:.2f}x{targets}",
                f"max|Δθ| vs naive {err:.1e} rad; load {load:.1f}",
            ))  # fmt: skip
            raw[name] = {"in_process_s": t_in, "in_process_all_s": walls,
                         "in_process_cpu_s": cpu_in, "ros_s": t_ros, "naive_s": t_naive,
                         "naive_all_s": naive_walls, "pair_ratios": ratios, "ratio": ratio,
                         "naive_cpu_s": cpu_naive, "sim_s": sim, "max_dtheta": err,
                         "ros_all_s": ros_walls, "load_1min": load}  # fmt: skip
        if not quick:
            rep = ["reproduce", "--in-process", "--out", str(tmp / "rep"), "--overwrite",
                   "--no-progress"]  # fmt: skip
            _command(rep, env)  # warm: the bond-graph controllers' models, as a second run
            load = _load()
            t_rep = _command(rep, env)
            cpu_rep = LAST_CPU[0]
            # The naive loops of reproduce's own scenarios (not the 1 kHz drive, which it runs
            # only within the digital study).
            naive_all = sum(v["naive_s"] for k, v in raw.items() if k not in TARGETED)
            t_rep_ros = _command(["reproduce", "--out", str(tmp / "rep_ros"), "--overwrite",
                                  "--no-progress"], env)  # fmt: skip
            sec.rows.append(Row(
                "servo-sim reproduce (every scenario, figures, REPORT.md)",
                f"--in-process {fmt_time(t_rep)} (CPU {fmt_time(cpu_rep)} on "
                f"{parallel_workers()} workers); through ROS {fmt_time(t_rep_ros)}",
                f"naive loops of the runs above {fmt_time(naive_all)}",
                f"in-process {naive_all / t_rep:.1f}x; target < 10 s: "
                f"{'met' if t_rep < 10 else 'missed'}",
                f"figures and report included in this project's time; load {load:.1f}",
            ))  # fmt: skip
            raw["reproduce"] = {"in_process_s": t_rep, "in_process_cpu_s": cpu_rep,
                                "ros_s": t_rep_ros, "naive_s": naive_all,
                                "load_1min": load}  # fmt: skip
        one_s = tmp / "one_second.yaml"
        text = (EXPERIMENTS / "arsmc_motor.yaml").read_text().replace("duration: 10.0",
                                                                      "duration: 1.0")  # fmt: skip
        one_s.write_text(text.replace("../", str(ROOT / "config") + "/"))
        run_args = ["run", str(one_s), "--in-process", "--out", str(tmp / "one"), "--overwrite",
                    "--no-progress"]  # fmt: skip
        cli = ["-m", "servo_sim.cli"]
        for args in ([*cli, "--help"], [*cli, *run_args]):
            _import_seconds(args, env)  # compiled bytecode and the model cache warm
        imports = {"--help": _import_seconds([*cli, "--help"], env),
                   "1 s run": _import_seconds([*cli, *run_args], env)}  # fmt: skip
        t_numpy = _import_seconds(["-c", "import numpy"], env)
        sec.rows.append(Row(
            "start-up: imports (python -X importtime, warm model cache)",
            f"--help {fmt_time(imports['--help'])}; 1 s arsmc_motor --in-process "
            f"{fmt_time(imports['1 s run'])}",
            f"`import numpy` alone {fmt_time(t_numpy)}",
            f"1 s run = {imports['1 s run'] / t_numpy:.1f}x numpy's import; target < 0.5 s: "
            f"{'met' if imports['1 s run'] < 0.5 else 'missed'}",
            "no sympy, scipy, rclpy or python-control imported (cached model)",
        ))  # fmt: skip
        raw["imports"] = {**imports, "numpy": t_numpy}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    sec.notes.append(
        "Wall times of the full commands in child processes (median of the repeats for "
        "in-process, one ROS run each), each in-process run followed at once by the naive loop "
        "in the suite's process on the same experiments, the ratio the median of those pairs' "
        "ratios; all in one run on the shared 2-core VM, so compare the ratios; CPU "
        "is user + sys of the command and its worker processes (reproduce spreads its runs and "
        "figures over the cores), which load on the machine does not inflate as it does wall "
        "time; load = the 1-minute load average before the timed runs. The model cache "
        "(motor_sim.model_cache) and compiled bytecode are warm, as on a user's second run. "
        "RTF = simulated time over wall time."
    )
    sec.raw = raw
    return sec

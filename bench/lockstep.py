"""Section 3: lockstep through ROS against a bare rclpy ping-pong with the same QoS/executor."""

from __future__ import annotations

import os
import statistics

from bench.common import EXPERIMENTS, Row, Section
from bench.lockstep_profile import profiled_run
from bench.ros_common import pingpong, ros_run
from servo_sim.experiment import load_experiment

EXECUTORS = ("events", "single")


def _median_of(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def _median_cpu(runs: list[dict]) -> dict[str, float]:
    """Per node process, the median over the runs of its CPU µs per steady step."""
    names = set.intersection(*(set(r.get("cpu_us_per_step") or {}) for r in runs))
    return {n: statistics.median(r["cpu_us_per_step"][n] for r in runs) for n in sorted(names)}


def _breakdown(sec: Section, exp, duration: float) -> None:
    """Rows of one profiled run (EventsExecutor): per node, what a step costs where."""
    prof = profiled_run(exp, "events", duration)
    sec.raw["profile"] = prof
    cpu = sec.raw["events"].get("cpu_us_per_step", {})
    modules = {"motor_sim": "plant_node", "reference_generator": "reference_node"}
    for node, part in prof["profile"].items():
        process = modules.get(node, "controller_node")
        sec.rows.append(
            Row(f"  profiled step ({prof['steps_per_s']:.0f} steps/s under cProfile): {node}",
                f"publish {part['publishes_per_step']:.1f} msg x {part['us_per_publish']:.0f} µs"
                f" = {part['publish_us_per_step']:.0f} µs; Python {part['python_us_per_step']:.0f}"
                f" µs; blocked in wait/take {part['wait_us_per_step']:.0f} µs",
                f"process CPU {cpu.get(process, float('nan')):.0f} µs per step (unprofiled)",
                "—", "publish and wait: wall time of the C calls; Python: upper bound")
        )  # fmt: skip


def run(quick: bool) -> Section:
    sec = Section("lockstep", "3. Lockstep through ROS (full node graph) vs bare ping-pong")
    exp = load_experiment(EXPERIMENTS / "arsmc_motor_1khz.yaml")
    duration = 0.3 if quick else 3.0
    n_ping = 300 if quick else 3000
    repeats = 1 if quick else 3
    for kind in EXECUTORS:
        bares, fulls = [], []
        for _ in range(repeats):  # interleaved, so a slow phase of the machine hits both
            bares.append(pingpong(kind, n_ping))
            fulls.append(ros_run(exp, kind, duration))
        shares = [f["steps_per_s"] / b["rate"] for f, b in zip(fulls, bares, strict=True)]
        bare_rate, full_rate = _median_of(bares, "rate"), _median_of(fulls, "steps_per_s")
        sec.raw[kind] = {
            "pingpong": {**bares[-1], "rate": bare_rate, "rates": [b["rate"] for b in bares]},
            "full_graph": {
                **fulls[-1],
                "steps_per_s": full_rate,
                "rates": [f["steps_per_s"] for f in fulls],
                "real_time_factor": full_rate * exp.plant_settings.period,
            },
            "shares": shares,
            "share": statistics.median(shares),
        }
        timeouts = sum(f["command_timeouts"] or 0 for f in fulls)
        sec.rows.append(
            Row(f"arsmc_motor {duration:g} s at 1 kHz, {kind} executor: steps/s",
                f"{full_rate:.0f} steps/s (RTF {full_rate * exp.plant_settings.period:.2f})",
                f"{bare_rate:.0f} round trips/s",
                f"{statistics.median(shares):.0%} of bare "
                f"({', '.join(f'{s:.0%}' for s in shares)})",
                f"{timeouts} command timeouts")
        )  # fmt: skip
        cpu = _median_cpu(fulls)
        sec.raw[kind]["cpu_us_per_step"] = cpu
        sec.raw[kind]["load_average"] = os.getloadavg()
        if cpu:
            sec.rows.append(
                Row(f"  {kind} executor: CPU per step by process",
                    ", ".join(f"{name} {us:.0f} µs" for name, us in sorted(cpu.items())),
                    "ping-pong: 2 processes, 1 message each way per round trip",
                    f"total {sum(cpu.values()):.0f} µs per step on 2 cores",
                    f"load average {os.getloadavg()[0]:.1f}")
            )  # fmt: skip
    if not quick:  # one more ROS run: the quick suite stays as long as it was
        _breakdown(sec, exp, duration)
    ev, st = sec.raw["events"], sec.raw["single"]
    sec.rows.append(
        Row("EventsExecutor / SingleThreadedExecutor",
            f"full graph {ev['full_graph']['steps_per_s'] / st['full_graph']['steps_per_s']:.2f}x",
            f"ping-pong {ev['pingpong']['rate'] / st['pingpong']['rate']:.2f}x", "—", "—")
    )  # fmt: skip
    sec.notes.append(
        f"Median of {repeats} interleaved pairs (ping-pong, then the full graph), each pair's "
        "ratio in brackets. Steps/s from the plant's progress lines, timestamped by polling "
        "DIR/logs/motor_sim.stdout every 5 ms (first to last line, so start-up and shutdown "
        "are excluded). Each run and each ping-pong in its own domain (reserve_domain, "
        "localhost discovery, the shipped Fast DDS profile). Per step the full graph publishes"
        " 3 messages and two batches of 20 steps: the plant /motor/state (to the controller "
        "and the reference generator), the controller its command (to the plant and the "
        "recorder), the reference generator /reference (up to 50 steps ahead, off the critical"
        " path); every 20 steps the plant's /motor/state/batch and the controller's "
        "/arsmc_controller/signals/batch go to the recorder, which writes /clock, "
        "/joint_states, /motor/tach_voltage, /motor/voltage, /motor/current and the signals "
        "into the bag from them (they go on the wire only to subscribers, and this graph has "
        "none). The plant and the controller are bound to one core with the events executor "
        "(servo_sim.orchestration.ros_run pin_loop), not with the single one. The ping-pong "
        "publishes one message each way and is not bound. CPU per step: utime + stime of each "
        "node process from /proc, sampled with the progress lines, from 20 % of the run to its"
        " last sample before any node exited, over the steps in between (median of the runs). "
        "Profiled rows: one more EventsExecutor run with every node's spin under cProfile "
        "(SERVO_SIM_PROFILE, bench/lockstep_profile.py), per step: publishes x wall µs per "
        "rclpy publish call, the node's Python code (an upper bound: cProfile slows it), the "
        "time blocked in the executor's wait and take. Machine load average in the CPU rows; "
        "re-run this section alone with `OPENBLAS_NUM_THREADS=1 .venv/bin/python -m "
        "bench.runner --only lockstep`."
    )
    return sec

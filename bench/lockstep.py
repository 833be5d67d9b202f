"""Section 3: lockstep through ROS against a bare rclpy ping-pong with the same QoS/executor."""

from __future__ import annotations

import statistics

from bench.common import EXPERIMENTS, Row, Section
from bench.ros_common import pingpong, ros_run
from servo_sim.experiment import load_experiment

EXECUTORS = ("events", "single")


def _median_of(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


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
    ev, st = sec.raw["events"], sec.raw["single"]
    sec.rows.append(
        Row("EventsExecutor / SingleThreadedExecutor",
            f"full graph {ev['full_graph']['steps_per_s'] / st['full_graph']['steps_per_s']:.2f}x",
            f"ping-pong {ev['pingpong']['rate'] / st['pingpong']['rate']:.2f}x", "—", "—")
    )  # fmt: skip
    sec.notes.append(
        f"Median of {repeats} interleaved pairs (ping-pong, then the full graph), each pair's "
        "ratio in brackets. Steps/s from the plant's progress lines, timestamped by polling "
        "DIR/logs/motor_sim.stdout every 5 ms (first to last line, so start-up and shutdown are "
        "excluded). Each run and each ping-pong in its own domain (reserve_domain, localhost "
        "discovery, the shipped Fast DDS profile). Per step the full graph publishes 8 "
        "messages: the plant 5 (/joint_states, /motor/tach_voltage, /clock, /motor/voltage, "
        "/motor/current), the reference generator 1 (one step ahead, off the critical path), "
        "the controller 2 (command, /arsmc_controller/signals); the recorder takes all 8. The "
        "ping-pong publishes one message each way."
    )
    return sec

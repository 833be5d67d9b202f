"""Section 3: lockstep through ROS against a bare rclpy ping-pong with the same QoS/executor."""

from __future__ import annotations

from bench.common import EXPERIMENTS, Row, Section
from bench.ros_common import pingpong, ros_run
from servo_sim.experiment import load_experiment

EXECUTORS = ("events", "single")


def run(quick: bool) -> Section:
    sec = Section("lockstep", "3. Lockstep through ROS (full node graph) vs bare ping-pong")
    exp = load_experiment(EXPERIMENTS / "arsmc_motor.yaml")
    duration = 0.3 if quick else 3.0
    n_ping = 300 if quick else 5000
    for kind in EXECUTORS:
        bare = pingpong(kind, n_ping)
        full = ros_run(exp, kind, duration)
        sec.raw[kind] = {"pingpong": bare, "full_graph": full}
        share = full["steps_per_s"] / bare["rate"]
        sec.rows.append(
            Row(f"arsmc_motor {duration:g} s at 1 kHz, {kind} executor: steps/s",
                f"{full['steps_per_s']:.0f} steps/s (RTF {full['real_time_factor']:.2f})",
                f"{bare['rate']:.0f} round trips/s",
                f"{share:.0%} of bare", f"{full['command_timeouts']} command timeouts")
        )  # fmt: skip
    ev, st = sec.raw["events"], sec.raw["single"]
    sec.rows.append(
        Row("EventsExecutor / SingleThreadedExecutor",
            f"full graph {ev['full_graph']['steps_per_s'] / st['full_graph']['steps_per_s']:.2f}x",
            f"ping-pong {ev['pingpong']['rate'] / st['pingpong']['rate']:.2f}x", "—", "—")
    )  # fmt: skip
    sec.notes.append(
        "Steps/s from the plant's progress lines, timestamped by polling DIR/logs/motor_sim.stdout "
        "every 5 ms (first to last line, so start-up and shutdown are excluded). Each run and "
        "each ping-pong in its own domain (reserve_domain, localhost discovery). Per step the "
        "full graph moves 5 plant messages, 1 reference, 1 command and 7 signals, each also to "
        "the recorder; the ping-pong moves one message each way."
    )
    return sec

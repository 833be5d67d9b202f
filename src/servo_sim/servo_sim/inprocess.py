"""``servo-sim run --in-process``: the same experiment with the same classes, without ROS.

The loop is the nodes' lockstep loop, step for step: the plant's sample of step k, the reference
and every controller's answer to it (or the voltage source's), then the step with the active
command. It writes the bag the recorder would have written, message for message, so the two
kinds of run can be compared sample by sample.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from controllers.base import Measurement
from controllers.registry import make_law
from motor_sim import topics
from motor_sim.plant_settings import build_plant
from motor_sim.profiles import parse_profile_text
from servo_sim import bag_writer as bw
from servo_sim import run_files
from servo_sim.experiment import Experiment
from servo_sim.progress import Progress
from servo_sim.run import RunResult
from servo_sim.topology import recorded_topics, signal_topics


def run_in_process(
    exp: Experiment, out: Path, overwrite: bool = False, progress: bool = True
) -> RunResult:
    """Run ``exp`` in this process into ``out`` (bag and run.json, as a ROS run)."""
    out = run_files.prepare_output(out, overwrite)
    bag = out / "bag"
    plant = build_plant(exp.plant_settings)
    types = recorded_topics(exp, plant.eqs.output_names)
    load_profile = parse_profile_text("load_torque_profile", exp.plant_settings.load_torque_profile)
    reference = exp.reference.generator() if exp.reference is not None else None
    laws = [
        (spec, make_law(spec.kind, spec.gains), signal_topics(spec)) for spec in exp.controllers
    ]
    steps = exp.steps
    bar = Progress(exp.duration, enabled=progress, label=exp.name)
    started = time.time()
    every = max(1, steps // 100)
    source = ""
    driver_counts: dict[str, dict[str, int]] = {n: {} for n in exp.driver_nodes}

    def count(node: str, topic: str) -> None:
        driver_counts[node][topic] = driver_counts[node].get(topic, 0) + 1

    with bw.SimBagWriter(bag, types) as writer:
        for k in range(steps + 1):
            s = plant.sample()
            ns = s.stamp_ns
            writer.write(topics.CLOCK, ns, bw.clock(ns))
            writer.write(topics.JOINT_STATES, ns, bw.joint_state(ns, s.theta, s.omega, s.torque))
            writer.write(topics.VOLTAGE, ns, bw.scalar(ns, s.voltage, source))
            if topics.TACH_VOLTAGE in types:
                writer.write(topics.TACH_VOLTAGE, ns, bw.scalar(ns, s.tach_voltage))
            if topics.CURRENT in types:
                writer.write(topics.CURRENT, ns, bw.scalar(ns, s.current))
            if k % every == 0:
                bar.update(s.t)
            commands: dict[str, float] = {}
            if reference is None:
                commands["voltage_source"] = exp.voltage_profile(s.t).value
                writer.write(
                    topics.VOLTAGE_COMMAND,
                    ns,
                    bw.scalar(ns, commands["voltage_source"], "voltage_source"),
                )
                count("voltage_source", topics.VOLTAGE_COMMAND)
            else:
                ref = reference(s.t)
                writer.write(
                    topics.REFERENCE, ns, bw.reference(ns, ref.theta, ref.omega, ref.accel)
                )
                count("reference_generator", topics.REFERENCE)
                for spec, law, signal_topic in laws:
                    tach = (
                        s.tach_voltage
                        if getattr(law.gains, "feedback", "") == "tach_voltage"
                        else math.nan
                    )
                    u = law.update(s.t, Measurement(s.theta, s.omega, tach), ref)
                    commands[spec.node] = u
                    writer.write(topics.VOLTAGE_COMMAND, ns, bw.scalar(ns, u, spec.node))
                    count(spec.node, topics.VOLTAGE_COMMAND)
                    values = law.signals
                    for signal, topic in signal_topic.items():
                        writer.write(topic, ns, bw.scalar(ns, values[signal]))
                        count(spec.node, topic)
            if k == steps:
                break
            source = exp.active or "voltage_source"
            load = 0.0
            if load_profile is not None:
                load = load_profile(s.t).value
                writer.write(topics.APPLIED_LOAD_TORQUE, ns, bw.wrench_torque(ns, load))
            plant.step(commands[source], load)
        reported = set().union(*driver_counts.values()) | {topics.PUBLICATION_REPORT}
        plant_counts = {t: c for t, c in writer.counts.items() if t not in reported}
        writer.write(
            topics.PUBLICATION_REPORT, plant.stamp_ns, bw.report("motor_sim", plant_counts)
        )
        for node, counts in driver_counts.items():
            writer.write(topics.PUBLICATION_REPORT, plant.stamp_ns, bw.report(node, counts))
        message_counts = dict(writer.counts)
    bar.close()
    summary = run_files.summary(
        exp,
        mode="in-process",
        parameters={"motor_sim": dict(exp.plant_params)},
        domain_id=None,
        started=started,
        wall=time.time() - started,
        plant_end={
            "steps": plant.step_index,
            "t": plant.stamp_ns * 1e-9,
            "command_timeouts": 0,
            "rejected_commands": plant.rejected_commands,
            "clamped_commands": plant.clamped_commands,
            "counts": plant_counts,
        },
        recorder_end={"counts": message_counts, "complete": True},
    )
    run_files.write_run_json(out, summary)
    return RunResult(out=out, bag=bag, summary=summary)

"""``servo-sim run --in-process``: the same experiment with the same classes, without ROS.

The loop is the lockstep loop of the nodes, step for step: the plant's sample of step k, the
command answering it, then the step. It writes the bag the recorder would have written, so the
two kinds of run can be compared sample by sample.
"""

from __future__ import annotations

import time
from pathlib import Path

from motor_sim.plant_settings import build_plant

from motor_sim import topics
from servo_sim import bag_writer as bw
from servo_sim import run_files
from servo_sim.experiment import Experiment
from servo_sim.progress import Progress
from servo_sim.run import RunResult


def run_in_process(
    exp: Experiment, out: Path, overwrite: bool = False, progress: bool = True
) -> RunResult:
    """Run ``exp`` in this process into ``out`` (bag and run.json, as a ROS run)."""
    out = run_files.prepare_output(out, overwrite)
    bag = out / "bag"
    plant = build_plant(exp.plant_settings)
    types = {
        t: topics.MESSAGE_TYPES[t]
        for t in (topics.CLOCK, topics.JOINT_STATES, topics.VOLTAGE, topics.VOLTAGE_COMMAND)
    }
    if plant.has_output("tach_voltage"):
        types[topics.TACH_VOLTAGE] = topics.MESSAGE_TYPES[topics.TACH_VOLTAGE]
    if plant.has_current:
        types[topics.CURRENT] = topics.MESSAGE_TYPES[topics.CURRENT]
    if exp.load_torque_profile is not None:
        types[topics.LOAD_TORQUE] = topics.MESSAGE_TYPES[topics.LOAD_TORQUE]
    types[topics.PUBLICATION_REPORT] = bw.REPORT_TYPE
    steps = exp.steps
    bar = Progress(exp.duration, enabled=progress, label=exp.name)
    started = time.time()
    every = max(1, steps // 100)
    with bw.SimBagWriter(bag, types) as writer:
        for k in range(steps + 1):
            s = plant.sample()
            ns = s.stamp_ns
            writer.write(topics.CLOCK, ns, bw.clock(ns))
            writer.write(topics.JOINT_STATES, ns, bw.joint_state(ns, s.theta, s.omega, s.torque))
            writer.write(topics.VOLTAGE, ns, bw.scalar(ns, s.voltage))
            if topics.TACH_VOLTAGE in types:
                writer.write(topics.TACH_VOLTAGE, ns, bw.scalar(ns, s.tach_voltage))
            if topics.CURRENT in types:
                writer.write(topics.CURRENT, ns, bw.scalar(ns, s.current))
            if k % every == 0:
                bar.update(s.t)
            if k == steps:
                break
            load = 0.0
            if exp.load_torque_profile is not None:
                load = exp.load_torque_profile(s.t).value
                writer.write(topics.LOAD_TORQUE, ns, bw.wrench_torque(ns, load))
            command = exp.voltage_profile(s.t).value
            writer.write(topics.VOLTAGE_COMMAND, ns, bw.scalar(ns, command))
            plant.step(command, load)
        plant_counts = {
            t: c
            for t, c in writer.counts.items()
            if t not in (topics.VOLTAGE_COMMAND, topics.LOAD_TORQUE, topics.PUBLICATION_REPORT)
        }
        source_counts = {
            t: writer.counts[t]
            for t in (topics.VOLTAGE_COMMAND, topics.LOAD_TORQUE)
            if t in writer.counts
        }
        writer.write(
            topics.PUBLICATION_REPORT, plant.stamp_ns, bw.report("motor_sim", plant_counts)
        )
        writer.write(
            topics.PUBLICATION_REPORT, plant.stamp_ns, bw.report("voltage_source", source_counts)
        )
        counts = dict(writer.counts)
    bar.close()
    summary = {
        "experiment": {
            "name": exp.name,
            "path": str(exp.path),
            "description": exp.description,
            "content": exp.raw,
        },
        "mode": "in-process",
        "parameters": {"motor_sim": dict(exp.plant_params)},
        "model_values": dict(exp.plant_settings.model_values),
        "versions": run_files.versions(),
        "ros_domain_id": None,
        "started_unix": started,
        "wall_time": time.time() - started,
        "steps": plant.step_index,
        "sim_time": plant.stamp_ns * 1e-9,
        "command_timeouts": 0,
        "rejected_commands": plant.rejected_commands,
        "clamped_commands": plant.clamped_commands,
        "published_counts": plant_counts,
        "message_counts": counts,
        "recording_complete": True,
        "exit_codes": {},
        "interrupted": False,
        "failure": None,
    }
    run_files.write_run_json(out, summary)
    return RunResult(out=out, bag=bag, summary=summary)

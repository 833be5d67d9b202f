"""``servo-sim run --in-process``: the same experiment with the same classes, without ROS.

:func:`servo_sim.simulate.simulate` steps the loop as the nodes do; this module writes its trace
to the bag the recorder would have written, message for message, so the two kinds of run can be
compared sample by sample.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from motor_sim import nodes, topics
from servo_sim import bag_writer as bw
from servo_sim import run_files
from servo_sim.experiment import Experiment
from servo_sim.progress import Progress
from servo_sim.run_files import RunResult
from servo_sim.simulate import Trace, simulate
from servo_sim.topology import published_signals, recorded_topics


def write_trace(
    exp: Experiment, trace: Trace, bag: Path, plant_outputs: tuple[str, ...]
) -> dict[str, dict[str, int]]:
    """Write ``trace`` as the run's bag; returns what each node would report as published."""
    types = recorded_topics(exp, plant_outputs, ros=False)
    p = trace.plant
    reported: dict[str, dict[str, int]] = {nodes.PLANT: {}}
    with bw.SimBagWriter(bag, types) as writer:
        for k, ns in enumerate(trace.stamp_ns.tolist()):
            writer.write(topics.CLOCK, ns, bw.clock(ns))
            writer.write(
                topics.JOINT_STATES,
                ns,
                bw.joint_state(ns, p["theta"][k], p["omega"][k], p["torque"][k]),
            )
            if topics.TACH_VOLTAGE in types:
                writer.write(topics.TACH_VOLTAGE, ns, bw.scalar(ns, p["tach_voltage"][k]))
            writer.write(topics.VOLTAGE, ns, bw.scalar(ns, p["voltage"][k], trace.source[k]))
            if topics.CURRENT in types:
                writer.write(topics.CURRENT, ns, bw.scalar(ns, p["current"][k]))
            if trace.reference:
                r = trace.reference
                writer.write(
                    topics.REFERENCE,
                    ns,
                    bw.reference(ns, r["theta"][k], r["omega"][k], r["accel"][k]),
                )
            for node, command in trace.commands.items():
                writer.write(topics.VOLTAGE_COMMAND, ns, bw.scalar(ns, command[k], node))
            for spec in exp.controllers:
                names = published_signals(spec)
                if names:
                    values = trace.signals[spec.node]
                    writer.write(
                        topics.controller_signals(spec.node),
                        ns,
                        bw.named_values(ns, names.values(), [values[s][k] for s in names]),
                    )
            for ens, node, event, result in trace.events:
                if ens == ns:
                    writer.write(topics.EVENTS, ns, bw.event_record(ns, node, event, result))
            if trace.load_torque is not None and k < trace.steps:
                writer.write(
                    topics.APPLIED_LOAD_TORQUE, ns, bw.wrench_torque(ns, trace.load_torque[k])
                )
        counts = dict(writer.counts)
        n = len(trace.stamp_ns)
        plant_topics = [
            topics.CLOCK,
            topics.JOINT_STATES,
            topics.VOLTAGE,
            topics.TACH_VOLTAGE,
            topics.CURRENT,
            topics.APPLIED_LOAD_TORQUE,
        ]
        reported[nodes.PLANT] = {t: counts[t] for t in plant_topics if t in counts}
        if trace.reference:
            reported[nodes.REFERENCE] = {topics.REFERENCE: n}
        for node in trace.commands:
            reported[node] = {topics.VOLTAGE_COMMAND: n}
        for spec in exp.controllers:
            if published_signals(spec):
                reported[spec.node][topics.controller_signals(spec.node)] = n
        for _, node, _, _ in trace.events:
            node_counts = reported.setdefault(node, {})
            node_counts[topics.EVENTS] = node_counts.get(topics.EVENTS, 0) + 1
        last = int(trace.stamp_ns[-1])
        for node, node_counts in reported.items():
            writer.write(topics.PUBLICATION_REPORT, last, bw.report(node, node_counts))
        reported["_recorded"] = dict(writer.counts)
    return reported


def run_in_process(
    exp: Experiment,
    out: Path,
    overwrite: bool = False,
    progress: bool = True,
    on_progress: Callable[[float], None] | None = None,
    observe: Callable[[int, Trace], None] | None = None,
) -> RunResult:
    """Run ``exp`` in this process into ``out`` (bag and run.json, as a ROS run);
    ``observe`` as in :func:`servo_sim.simulate.simulate`."""
    out = run_files.prepare_output(out, overwrite)
    bag = out / "bag"
    bar = Progress(exp.duration, enabled=progress and on_progress is None, label=exp.name)
    every = max(1, exp.steps // 100)
    started = time.time()

    def on_step(k: int, t: float) -> None:
        if k % every == 0:
            bar.update(t)
            if on_progress is not None:
                on_progress(t)

    trace = simulate(exp, on_step=on_step, observe=observe)
    bar.close()
    reported = write_trace(exp, trace, bag, run_files.plant_outputs(exp))
    recorded = reported.pop("_recorded")
    summary = run_files.summary(
        exp,
        mode="in-process",
        parameters={nodes.PLANT: dict(exp.plant_params)},
        domain_id=None,
        started=started,
        wall=time.time() - started,
        plant_end={
            "steps": trace.steps,
            "t": float(trace.stamp_ns[-1]) * 1e-9,
            "command_timeouts": 0,
            "rejected_commands": trace.rejected_commands,
            "clamped_commands": trace.clamped_commands,
            "counts": reported[nodes.PLANT],
        },
        recorder_end={"counts": recorded, "complete": True},
    )
    run_files.write_run_json(out, summary)
    return RunResult(out=out, bag=bag, summary=summary)

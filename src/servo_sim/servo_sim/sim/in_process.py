"""``servo-sim run --in-process``: the same experiment with the same classes, without ROS.

:func:`servo_sim.sim.loop.simulate` steps the loop as the nodes do; this module writes its trace
to the bag the recorder would have written, message for message, so the two kinds of run can be
compared sample by sample.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from motor_sim import nodes, topics, torque_rating
from motor_sim.plant import period_to_ns
from servo_sim.experiment import Experiment
from servo_sim.experiment.topology import published_signals, recorded_topics
from servo_sim.progress import Progress
from servo_sim.recording import bag_writer as bw
from servo_sim.recording import cdr_bulk as cdr
from servo_sim.recording.bag_bulk import RecordStream
from servo_sim.results import rundir as run_files
from servo_sim.results.run_result import RunResult
from servo_sim.sim.loop import Trace, simulate
from servo_sim.sim.trace_data import trace_run_data

#: What the plant node publishes, in the order its report lists them.
PLANT_TOPICS = (
    topics.CLOCK,
    topics.JOINT_STATES,
    topics.VOLTAGE,
    topics.TACH_VOLTAGE,
    topics.CURRENT,
    topics.APPLIED_LOAD_TORQUE,
)


def write_trace(
    exp: Experiment, trace: Trace, bag: Path, plant_outputs: tuple[str, ...]
) -> dict[str, dict[str, int]]:
    """Write ``trace`` as the run's bag; returns what each node would report as published.

    The per-step messages are serialized for all steps at once
    (:mod:`servo_sim.recording.cdr_bulk`) and written in one pass
    (:mod:`servo_sim.recording.bag_bulk`); the bag is byte-equal to the one
    :func:`write_trace_messages` writes message by message with rosbags.
    """
    types = recorded_topics(exp, plant_outputs, ros=False)
    with bw.SimBagWriter(bag, types) as writer:
        stream = trace_stream(exp, trace, types, writer.channel_ids)
        writer.write_stream(stream)
        reported = _reported(exp, trace, writer)
        stream = RecordStream()
        last = int(trace.stamp_ns[-1])
        for seq, (node, node_counts) in enumerate(reported.items()):
            data = bw.report_bytes(node, node_counts)
            cid = writer.channel_ids[topics.PUBLICATION_REPORT]
            stream.add_bytes(cid, last, len(trace.stamp_ns), 0, seq, data)
        writer.write_stream(stream)
        reported["_recorded"] = dict(writer.counts)
    return reported


def trace_stream(
    exp: Experiment, trace: Trace, types: dict[str, str], channels: dict[str, int]
) -> RecordStream:
    """Every per-step message of ``trace`` in the order :func:`write_trace_messages` writes."""
    p = trace.plant
    n = len(trace.stamp_ns)
    ns = trace.stamp_ns
    steps = np.arange(n)
    st = cdr.stamps(ns)
    stream = RecordStream()
    slot = iter(range(1_000_000))

    def add(topic: str, layout: cdr.Layout, values: dict, rows=slice(None)) -> None:
        values = {**st, **values}
        k = steps[rows]
        stream.add(channels[topic], ns[rows], k, next(slot),
                   layout.fill(len(k), {f: values[f][rows] for f in layout.fields}))  # fmt: skip

    add(topics.CLOCK, cdr.clock(), {})
    js = cdr.joint_state([topics.OUTPUT_JOINT])
    add(topics.JOINT_STATES, js,
        {"position.0": p["theta"], "velocity.0": p["omega"], "effort.0": p["torque"]})  # fmt: skip
    if topics.TACH_VOLTAGE in types:
        add(topics.TACH_VOLTAGE, cdr.vector3_stamped(""), {"x": p["tach_voltage"]})
    sources = np.asarray(trace.source, dtype=object)
    voltage_slot = next(slot)
    for source in dict.fromkeys(trace.source):
        rows = np.flatnonzero(sources == source)
        layout = cdr.vector3_stamped(source)
        stream.add(channels[topics.VOLTAGE], ns[rows], rows, voltage_slot,
                   layout.fill(len(rows), {**{f: v[rows] for f, v in st.items()},
                                           "x": p["voltage"][rows]}))  # fmt: skip
    if topics.CURRENT in types:
        add(topics.CURRENT, cdr.vector3_stamped(""), {"x": p["current"]})
    if trace.reference:
        r = trace.reference
        add(topics.REFERENCE, cdr.joint_trajectory(topics.OUTPUT_JOINT),
            {"theta": r["theta"], "omega": r["omega"], "accel": r["accel"]})  # fmt: skip
    for node, command in trace.commands.items():
        add(topics.VOLTAGE_COMMAND, cdr.vector3_stamped(node), {"x": command})
    for spec in exp.controllers:
        names = published_signals(spec)
        if names:
            values = trace.signals[spec.node]
            layout = cdr.joint_state(list(names.values()), empty=("velocity", "effort"))
            add(topics.controller_signals(spec.node), layout,
                {f"position.{i}": values[s] for i, s in enumerate(names)})  # fmt: skip
    event_slot = next(slot)
    index = {int(v): k for k, v in enumerate(ns.tolist())} if trace.events else {}
    for seq, (ens, node, event, result) in enumerate(trace.events):
        data = bw.event_bytes(ens, node, event, result)
        stream.add_bytes(channels[topics.EVENTS], ens, index[ens], event_slot, seq, data)
    if trace.load_torque is not None:
        add(topics.APPLIED_LOAD_TORQUE, cdr.wrench_torque(),
            {"torque_z": np.append(trace.load_torque, 0.0)}, rows=slice(0, n - 1))  # fmt: skip
    return stream


def _reported(exp: Experiment, trace: Trace, writer: bw.SimBagWriter) -> dict[str, dict[str, int]]:
    """What each node would report as published, from what was written."""
    counts = dict(writer.counts)
    n = len(trace.stamp_ns)
    reported: dict[str, dict[str, int]] = {
        nodes.PLANT: {t: counts[t] for t in PLANT_TOPICS if t in counts}
    }
    if trace.reference:
        reported["reference_generator"] = {topics.REFERENCE: n}
    for node in trace.commands:
        reported[node] = {topics.VOLTAGE_COMMAND: n}
    for spec in exp.controllers:
        if published_signals(spec):
            reported[spec.node][topics.controller_signals(spec.node)] = n
    for _, node, _, _ in trace.events:
        node_counts = reported.setdefault(node, {})
        node_counts[topics.EVENTS] = node_counts.get(topics.EVENTS, 0) + 1
    return reported


def write_trace_messages(
    exp: Experiment, trace: Trace, bag: Path, plant_outputs: tuple[str, ...]
) -> dict[str, dict[str, int]]:
    """:func:`write_trace` message by message with rosbags' serializer (the reference)."""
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
        reported[nodes.PLANT] = {t: counts[t] for t in PLANT_TOPICS if t in counts}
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
    ``observe`` as in :func:`servo_sim.sim.loop.simulate`."""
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

    shown = bar.enabled or on_progress is not None
    trace = simulate(exp, on_step=on_step if shown else None, observe=observe)
    bar.close()
    outputs = run_files.plant_outputs(exp)
    reported = write_trace(exp, trace, bag, outputs)
    recorded = reported.pop("_recorded")
    data = trace_run_data(exp, trace, recorded_topics(exp, outputs, ros=False), reported, bag)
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
            "torque_rating": torque_rating.run_summary(
                trace.plant["torque"],
                exp.plant_settings.output_torque_rating,
                period_to_ns(exp.plant_settings.period) * 1e-9,
            ),
            "counts": reported[nodes.PLANT],
        },
        recorder_end={"counts": recorded, "complete": True},
    )
    run_files.write_run_json(out, summary)
    return RunResult(out=out, bag=bag, summary=summary, data=data)

"""The :class:`RunData` an in-process run's bag would read back as, built from its trace.

An in-process run computes its summary and metrics from this instead of reading the bag it
just wrote; ``tests/test_trace_data.py`` checks it equals
:func:`servo_sim.recording.bag_reader.read_bag` of that bag, series by series.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motor_sim import topics
from servo_sim.experiment import Experiment
from servo_sim.experiment.topology import REPORT_TYPE, published_signals
from servo_sim.recording.bag_reader import (
    CLOCK_TYPE,
    JOINT_STATE,
    JOINT_TRAJECTORY,
    SIGNALS_SUFFIX,
    SUPPORTED_TYPES,
    VECTOR3_STAMPED,
    WRENCH_STAMPED,
    RunData,
    Series,
)
from servo_sim.sim.loop import Trace


def trace_run_data(
    exp: Experiment,
    trace: Trace,
    topic_types: dict[str, str],
    reported: dict[str, dict[str, int]],
    bag: Path,
) -> RunData:
    """What ``read_bag(bag)`` returns for the bag that
    :func:`servo_sim.sim.in_process.write_trace` wrote."""
    p = trace.plant
    ns = trace.stamp_ns
    n = len(ns)
    blank = ("",) * n
    series: dict[str, Series] = {}

    def add(topic: str, msgtype: str, fields: dict, stamp=ns, frames=blank) -> None:
        series[topic] = Series(topic, msgtype, stamp, stamp, fields, frames)

    nan = np.full(n, np.nan)
    add(topics.CLOCK, CLOCK_TYPE, {}, frames=())
    add(topics.JOINT_STATES, JOINT_STATE,
        {"position": p["theta"], "velocity": p["omega"], "effort": p["torque"]})  # fmt: skip
    add(topics.VOLTAGE, VECTOR3_STAMPED, {"value": p["voltage"]}, frames=tuple(trace.source))
    for topic, name in ((topics.TACH_VOLTAGE, "tach_voltage"), (topics.CURRENT, "current")):
        if topic in topic_types:
            add(topic, VECTOR3_STAMPED, {"value": p[name]})
    if trace.reference:
        r = trace.reference
        add(topics.REFERENCE, JOINT_TRAJECTORY,
            {"positions": r["theta"], "velocities": r["omega"],
             "accelerations": r["accel"]})  # fmt: skip
    nodes = list(trace.commands)
    if nodes:
        values = np.column_stack([trace.commands[node] for node in nodes]).ravel()
        add(topics.VOLTAGE_COMMAND, VECTOR3_STAMPED, {"value": values},
            stamp=np.repeat(ns, len(nodes)), frames=tuple(nodes) * n)  # fmt: skip
    for spec in exp.controllers:
        names = published_signals(spec)
        if not names:
            continue
        topic = topics.controller_signals(spec.node)
        add(topic, JOINT_STATE, {"position": nan, "velocity": nan, "effort": nan})
        base = topic[: -len(SIGNALS_SUFFIX)]
        for signal, published in names.items():
            name = f"{base}/{published}"
            series[name] = Series(
                name, JOINT_STATE, ns, ns, {"value": trace.signals[spec.node][signal]}
            )
    if trace.load_torque is not None:
        add(topics.APPLIED_LOAD_TORQUE, WRENCH_STAMPED, {"torque_z": trace.load_torque},
            stamp=ns[:-1], frames=blank[:-1])  # fmt: skip
    for topic, msgtype in topic_types.items():
        if msgtype in SUPPORTED_TYPES and msgtype != REPORT_TYPE and topic not in series:
            empty = np.zeros(0, dtype=np.int64)
            series[topic] = Series(topic, msgtype, empty, empty, {})
    reports = {node: dict(counts) for node, counts in reported.items()}
    return RunData(path=bag, series=series, reports=reports, topic_types=dict(topic_types))

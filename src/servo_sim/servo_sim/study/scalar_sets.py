"""One set of a study through the exact scalar loop, measured as ``servo-sim run --in-process``.

The set's experiment is stepped by :func:`servo_sim.sim.loop.simulate`, the loop of an
in-process run, and its table is the one that run's metrics read: ``build_table`` of
:func:`servo_sim.sim.trace_data.trace_run_data`, which equals the table of the bag the run
writes. So a set's row is the single run's ``servo-sim metrics``, bit for bit (no bag is
written: nothing here touches the disk).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from servo_sim.analysis.export import build_table
from servo_sim.analysis.metrics import compute_metrics
from servo_sim.experiment import Experiment
from servo_sim.experiment.topology import recorded_topics
from servo_sim.results.rundir import plant_outputs
from servo_sim.sim.loop import simulate
from servo_sim.sim.trace_data import trace_run_data
from servo_sim.study.sets import run_info


def scalar_set(exp: Experiment) -> tuple[dict[str, Any], int, int]:
    """(metrics, rejected commands, clamped commands) of one run of ``exp``."""
    trace = simulate(exp)
    topic_types = recorded_topics(exp, plant_outputs(exp), ros=False)
    data = trace_run_data(exp, trace, topic_types, {}, Path(exp.name))
    metrics = compute_metrics(build_table(data), run_info(exp))
    return metrics, trace.rejected_commands, trace.clamped_commands


__all__ = ["scalar_set"]

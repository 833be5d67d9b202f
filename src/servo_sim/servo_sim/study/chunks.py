"""A chunk of a study: sets ``start .. start + n`` run as one vectorised batch, one row each.

:func:`run_chunk` is the worker function every executor runs (a process of the local pool or a
Dask worker): plain numpy/pyarrow, no rclpy import on this path. It returns an Arrow table with
the fixed :func:`schema`, so chunks of any size concatenate to the same bytes.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa

from controllers.base import GainError
from motor_sim.plant import PlantError
from servo_sim.analysis.metrics import METRIC_UNITS
from servo_sim.experiment import Experiment, load_experiments
from servo_sim.sim.batch import BatchError, BatchPlan, run_plan, simulate_batch, variant
from servo_sim.study import fast_sets
from servo_sim.study.batch_metrics import batch_metrics
from servo_sim.study.criteria import LABEL_METRICS, Criterion, judge
from servo_sim.study.sets import set_experiment, set_metrics
from servo_sim.study.spec import Parameter

#: Per-set columns besides the parameters and the metrics.
COUNT_COLUMNS = ("rejected_commands", "clamped_commands")


@dataclass(frozen=True)
class ChunkTask:
    """What a worker needs: the experiment file (same path on every worker), its overrides, the
    varied parameters, the sets' values and the criteria."""

    experiment: str
    overrides: tuple[tuple[str, Any], ...]
    params: tuple[Parameter, ...]
    start: int
    values: dict[str, np.ndarray]
    criteria: tuple[Criterion, ...]

    @property
    def size(self) -> int:
        """Number of sets in the chunk."""
        return len(next(iter(self.values.values())))


def metric_columns() -> list[tuple[str, pa.DataType]]:
    """Metric name -> Arrow type: strings for the labels, float64 for the rest."""
    return [(k, pa.string() if k in LABEL_METRICS else pa.float64()) for k in METRIC_UNITS]


def schema(keys: Sequence[str]) -> pa.Schema:
    """The results schema: set_id, one float64 column per varied key, metrics, counts, verdict."""
    fields = [pa.field("set_id", pa.int64(), nullable=False)]
    fields += [pa.field(k, pa.float64()) for k in keys]
    fields += [pa.field(k, t) for k, t in metric_columns()]
    fields += [pa.field(k, pa.int64()) for k in COUNT_COLUMNS]
    fields += [
        pa.field("passed", pa.bool_()),
        pa.field("failed", pa.string()),
        pa.field("error", pa.string()),
    ]
    return pa.schema(fields)


@functools.lru_cache(maxsize=4)
def _base(path: str, mtime_ns: int, overrides: tuple[tuple[str, Any], ...]) -> Experiment:
    return load_experiments(path, dict(overrides))[0]


def base_experiment(path: str, overrides: tuple[tuple[str, Any], ...] = ()) -> Experiment:
    """The study's experiment, loaded once per worker process (keyed by the file's mtime)."""
    return _base(path, os.stat(path).st_mtime_ns, overrides)


def run_chunk(task: ChunkTask) -> pa.Table:
    """Run the chunk's valid sets as one batch and return one row per set, in set order.

    The sets are set up and measured as arrays (:mod:`servo_sim.study.fast_sets`,
    :mod:`servo_sim.study.batch_metrics`); what those do not cover runs per set, with the same
    numbers either way.
    """
    base = base_experiment(task.experiment, task.overrides)
    prepared = fast_sets.prepare(base, task.params, task.values)
    if prepared is None:
        return _run_chunk_per_set(task, base)
    errors, valid, plan = prepared.errors, prepared.valid, prepared.plan
    batch = run_plan(_twice_if_alone(plan)) if plan is not None else None
    infos = prepared.run_infos * (batch.size // len(valid) if batch is not None else 1)

    def per_set(b: int) -> dict[str, Any]:
        j = valid[b % len(valid)]  # a lone set runs twice
        values = {k: float(v[j]) for k, v in task.values.items()}
        return set_metrics(batch, b, set_experiment(base, task.params, values))

    metrics = (
        batch_metrics(batch, plan.kind, infos, per_set)[: len(valid)] if batch is not None else []
    )
    by_set = dict(zip(valid, range(len(valid)), strict=True))
    return _table(task, errors, by_set, metrics, batch)


def _twice_if_alone(plan: BatchPlan) -> BatchPlan:
    """A batch of one set sums its products in another order than a batch of several (numpy's
    einsum path for one column); running a lone set twice keeps results independent of the
    chunking."""
    if plan.size != 1:
        return plan
    two = {k: np.concatenate([getattr(plan, k)] * 2) for k in ("A", "B", "G", "C", "D", "x0")}
    return dataclasses.replace(
        plan, **two, vmax=np.concatenate([plan.vmax] * 2), gains=list(plan.gains) * 2
    )


def _table(task, errors, by_set, metrics, batch) -> pa.Table:
    """One row per set: its values, metrics, counts and verdict (or its error)."""
    n = task.size
    rows: dict[str, list[Any]] = {f.name: [] for f in schema(list(task.values))}
    metric_names = [k for k, _ in metric_columns()]
    rows["set_id"] = list(range(task.start, task.start + n))
    for k, v in task.values.items():
        rows[k] = np.asarray(v, dtype=float).tolist()
    rejected = batch.rejected_commands.tolist() if batch is not None else []
    clamped = batch.clamped_commands.tolist() if batch is not None else []
    for j in range(n):
        b = by_set.get(j)
        if b is None:
            for k in (*metric_names, *COUNT_COLUMNS, "failed"):
                rows[k].append(None)
            rows["passed"].append(False)
            rows["error"].append(errors[j])
            continue
        values = metrics[b]
        for k in metric_names:
            rows[k].append(values.get(k))
        rows["rejected_commands"].append(int(rejected[b]))
        rows["clamped_commands"].append(int(clamped[b]))
        passed, failed = judge(task.criteria, values)
        rows["passed"].append(passed)
        rows["failed"].append(failed)
        rows["error"].append(None)
    return pa.table(rows, schema=schema(list(task.values)))


def _set_or_error(
    task: ChunkTask, base: Experiment, j: int
) -> tuple[Experiment | None, str | None]:
    """Set ``j``'s Experiment, or None and why its values are invalid (that set's row error)."""
    values = {k: float(v[j]) for k, v in task.values.items()}
    try:
        return set_experiment(base, task.params, values), None
    except (GainError, PlantError, ValueError, TypeError) as err:
        return None, str(err)


def _run_chunk_per_set(task: ChunkTask, base: Experiment) -> pa.Table:
    """The chunk with one Experiment per set (the path for what fast_sets does not cover)."""
    exps, errors = zip(*(_set_or_error(task, base, j) for j in range(task.size)), strict=True)
    valid = [j for j, exp in enumerate(exps) if exp is not None]
    run = [exps[j] for j in valid]
    batch = simulate_batch(run if len(run) != 1 else run * 2) if run else None
    metrics = [set_metrics(batch, b, exps[j]) for b, j in enumerate(valid)]
    return _table(task, list(errors), {j: b for b, j in enumerate(valid)}, metrics, batch)


def check_runnable(task: ChunkTask) -> None:
    """Run the chunk's first valid set for a few steps, so a spec the batch refuses (Coulomb
    friction, a second controller) fails before any worker starts; raises BatchError. A set
    whose values are invalid is not the spec's fault: it becomes its row's error, as any other
    set's would (a chunk with no valid set has nothing to try)."""
    base = base_experiment(task.experiment, task.overrides)
    for j in range(task.size):
        exp, _ = _set_or_error(task, base, j)
        if exp is not None:
            break
    else:
        return
    short = min(exp.duration, 5 * exp.plant_settings.period)
    simulate_batch([variant(exp, plant={"duration": short})] * 2)


def chunk_bounds(n_sets: int, chunk_size: int) -> list[tuple[int, int]]:
    """(start, stop) of every chunk."""
    return [(s, min(s + chunk_size, n_sets)) for s in range(0, n_sets, chunk_size)]


def default_chunk_size(steps: int) -> int:
    """Sets per chunk so a chunk's traces stay near 128 MB (17 float64 rows per set and step)."""
    return int(np.clip(1_000_000 // (steps + 1), 2, 1000))


__all__ = [
    "BatchError",
    "ChunkTask",
    "base_experiment",
    "check_runnable",
    "chunk_bounds",
    "default_chunk_size",
    "run_chunk",
    "schema",
]

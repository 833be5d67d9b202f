"""A chunk of a study: sets ``start .. start + n``, one row each, batched where the batch applies.

:func:`run_chunk` is the worker function every executor runs (a process of the local pool or a
Dask worker): plain numpy/pyarrow, no rclpy import on this path. The sets the vectorised batch
can run go through it together, the others one by one through the scalar loop
(:mod:`servo_sim.study.engines` decides, per set). It returns an Arrow table with the fixed
:func:`schema`, so chunks of any size concatenate to the same bytes.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pyarrow as pa

from controllers.base import GainError
from motor_sim.plant import PlantError
from servo_sim.analysis.metrics import METRIC_UNITS
from servo_sim.errors import USER_ERRORS
from servo_sim.experiment import Experiment, load_experiments
from servo_sim.sim.batch import BatchError, BatchPlan, run_plan, variant
from servo_sim.sim.loop import simulate
from servo_sim.study import engines, fast_sets
from servo_sim.study.batch_metrics import batch_metrics
from servo_sim.study.criteria import LABEL_METRICS, Criterion, judge
from servo_sim.study.scalar_sets import scalar_set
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
    """The results schema: set_id, one float64 column per varied key, metrics, counts, verdict,
    error, and the engine that ran the set (``batch`` or ``scalar``; null for an errored set)."""
    fields = [pa.field("set_id", pa.int64(), nullable=False)]
    fields += [pa.field(k, pa.float64()) for k in keys]
    fields += [pa.field(k, t) for k, t in metric_columns()]
    fields += [pa.field(k, pa.int64()) for k in COUNT_COLUMNS]
    fields += [
        pa.field("passed", pa.bool_()),
        pa.field("failed", pa.string()),
        pa.field("error", pa.string()),
        pa.field("engine", pa.string()),
    ]
    return pa.schema(fields)


@functools.lru_cache(maxsize=4)
def _base(path: str, mtime_ns: int, overrides: tuple[tuple[str, Any], ...]) -> Experiment:
    return load_experiments(path, dict(overrides))[0]


def base_experiment(path: str, overrides: tuple[tuple[str, Any], ...] = ()) -> Experiment:
    """The study's experiment, loaded once per worker process (keyed by the file's mtime)."""
    return _base(path, os.stat(path).st_mtime_ns, overrides)


class SetRow(NamedTuple):
    """A run set's metrics, the drive's counts and the engine that stepped it."""

    metrics: dict[str, Any]
    rejected: int
    clamped: int
    engine: str


def run_chunk(task: ChunkTask) -> pa.Table:
    """Run the chunk's valid sets and return one row per set, in set order.

    The sets the batch can run (:mod:`servo_sim.study.engines`) run as one batch, set up and
    measured as arrays where :mod:`servo_sim.study.fast_sets` and
    :mod:`servo_sim.study.batch_metrics` cover them (what those do not cover runs per set, with
    the same numbers either way); every other set runs alone through the scalar loop
    (:mod:`servo_sim.study.scalar_sets`).
    """
    base = base_experiment(task.experiment, task.overrides)
    if engines.structure_refusal(base) is not None:
        return _run_chunk_per_set(task, base)
    prepared = fast_sets.prepare(base, task.params, task.values)
    if prepared is None:
        return _run_chunk_per_set(task, base)
    errors, valid, plan = prepared.errors, prepared.valid, prepared.plan
    batch = run_plan(_twice_if_alone(plan)) if plan is not None else None
    infos = prepared.run_infos * (batch.size // len(valid) if batch is not None else 1)

    def per_set(b: int) -> dict[str, Any]:
        j = valid[b % len(valid)]  # a lone set runs twice
        return set_metrics(batch, b, set_experiment(base, task.params, _values(task, j)))

    metrics = (
        batch_metrics(batch, plan.kind, infos, per_set)[: len(valid)] if batch is not None else []
    )
    rows = _batch_rows(valid, metrics, batch)
    for j in prepared.scalar:
        exp = set_experiment(base, task.params, _values(task, j))
        rows[j], errors[j] = _scalar_row(exp)
    return _table(task, errors, rows)


def _values(task: ChunkTask, j: int) -> dict[str, float]:
    """Set ``j``'s value of every varied key."""
    return {k: float(v[j]) for k, v in task.values.items()}


def _batch_rows(sets: Sequence[int], metrics, batch) -> dict[int, SetRow | None]:
    """Set index -> its row, for ``sets`` run in ``batch`` (in that order)."""
    return {
        j: SetRow(
            metrics[b],
            int(batch.rejected_commands[b]),
            int(batch.clamped_commands[b]),
            engines.BATCH,
        )
        for b, j in enumerate(sets)
    }


def _scalar_row(exp: Experiment) -> tuple[SetRow | None, str | None]:
    """The set run through the scalar loop, or None and why it could not run (a user error of
    ``servo-sim run``: that set's row error, as an invalid value's)."""
    try:
        metrics, rejected, clamped = scalar_set(exp)
    except USER_ERRORS as err:
        return None, str(err)
    return SetRow(metrics, rejected, clamped, engines.SCALAR), None


#: The per-set arrays of a BatchPlan (first axis: the sets).
PLAN_ARRAYS = ("A", "B", "G", "C", "D", "x0", "vmax")


def _concat(plans: Sequence[BatchPlan]) -> BatchPlan:
    """One plan of the sets of ``plans``, in order (what ``plan_batch`` of all of them makes)."""
    if len(plans) == 1:
        return plans[0]
    stacked = {k: np.concatenate([getattr(p, k) for p in plans]) for k in PLAN_ARRAYS}
    gains = [g for p in plans for g in p.gains]
    return dataclasses.replace(plans[0], **stacked, gains=gains)


def _twice_if_alone(plan: BatchPlan) -> BatchPlan:
    """A batch of one set sums its products in another order than a batch of several (numpy's
    einsum path for one column); running a lone set twice keeps results independent of the
    chunking."""
    return _concat([plan, plan]) if plan.size == 1 else plan


def _table(task, errors, rows: dict[int, SetRow | None]) -> pa.Table:
    """One row per set: its values, metrics, counts, verdict and engine (or its error)."""
    n = task.size
    columns: dict[str, list[Any]] = {f.name: [] for f in schema(list(task.values))}
    metric_names = [k for k, _ in metric_columns()]
    columns["set_id"] = list(range(task.start, task.start + n))
    for k, v in task.values.items():
        columns[k] = np.asarray(v, dtype=float).tolist()
    for j in range(n):
        row = rows.get(j)
        if row is None:
            for k in (*metric_names, *COUNT_COLUMNS, "failed", "engine"):
                columns[k].append(None)
            columns["passed"].append(False)
            columns["error"].append(errors[j])
            continue
        for k in metric_names:
            columns[k].append(row.metrics.get(k))
        columns["rejected_commands"].append(row.rejected)
        columns["clamped_commands"].append(row.clamped)
        passed, failed = judge(task.criteria, row.metrics)
        columns["passed"].append(passed)
        columns["failed"].append(failed)
        columns["error"].append(None)
        columns["engine"].append(row.engine)
    return pa.table(columns, schema=schema(list(task.values)))


def _set_or_error(
    task: ChunkTask, base: Experiment, j: int
) -> tuple[Experiment | None, str | None]:
    """Set ``j``'s Experiment, or None and why its values are invalid (that set's row error)."""
    try:
        return set_experiment(base, task.params, _values(task, j)), None
    except (GainError, PlantError, ValueError, TypeError) as err:
        return None, str(err)


def _run_chunk_per_set(task: ChunkTask, base: Experiment) -> pa.Table:
    """The chunk with one Experiment per set (the path for what fast_sets does not cover):
    the sets the batch can run as one batch, the others through the scalar loop."""
    exps, errors = zip(*(_set_or_error(task, base, j) for j in range(task.size)), strict=True)
    errors = list(errors)
    plans: dict[int, BatchPlan] = {}
    scalar = []
    for j, exp in enumerate(exps):
        if exp is None:
            continue
        try:
            plan, _ = engines.set_plan(exp)
        except USER_ERRORS as err:  # its plant cannot be set up at these values
            errors[j] = str(err)
            continue
        if plan is None:
            scalar.append(j)
        else:
            plans[j] = plan
    batched = list(plans)
    batch = run_plan(_twice_if_alone(_concat(list(plans.values())))) if plans else None
    metrics = [set_metrics(batch, b, exps[j]) for b, j in enumerate(batched)]
    rows = _batch_rows(batched, metrics, batch)
    for j in scalar:
        rows[j], errors[j] = _scalar_row(exps[j])
    return _table(task, errors, rows)


def check_runnable(task: ChunkTask) -> None:
    """Run the chunk's first valid set for a few steps on its engine, so a spec that cannot run
    fails before any worker starts. A set whose values are invalid (or whose plant cannot be set
    up at them) is not the spec's fault: it becomes its row's error, as any other set's would (a
    chunk with no valid set has nothing to try)."""
    base = base_experiment(task.experiment, task.overrides)
    for j in range(task.size):
        exp, _ = _set_or_error(task, base, j)
        if exp is None:
            continue
        short = variant(exp, plant={"duration": min(exp.duration, 5 * exp.plant_settings.period)})
        try:
            plan, _ = engines.set_plan(short)
            if plan is None:
                simulate(short)
        except USER_ERRORS:
            continue
        if plan is not None:
            run_plan(_twice_if_alone(plan))
        return


def default_chunk_size(steps: int, engine: str = engines.BATCH) -> int:
    """Sets per chunk: for the batch, so a chunk's traces stay near 128 MB (17 float64 rows per
    set and step); for the scalar loop :func:`servo_sim.study.engines.scalar_chunk_size`."""
    if engine == engines.SCALAR:
        return engines.scalar_chunk_size(steps)
    return int(np.clip(1_000_000 // (steps + 1), 2, 1000))


def chunk_bounds(n_sets: int, chunk_size: int) -> list[tuple[int, int]]:
    """(start, stop) of every chunk."""
    return [(s, min(s + chunk_size, n_sets)) for s in range(0, n_sets, chunk_size)]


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

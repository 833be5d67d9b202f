"""``servo-sim sweep``'s loop: draw every set, hand chunks to an executor, keep what finishes.

The loop submits every missing chunk, writes each one as it completes (progress bar: sets/s and
ETA), and on Ctrl-C cancels what has not started, keeps the chunks already running when they
finish, records the study as interrupted and returns; ``--resume`` then runs only the rest.
"""

from __future__ import annotations

import resource
import sys
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, wait
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from servo_sim import termination
from servo_sim.results.outputs import check_output_dir
from servo_sim.results.rundir import versions
from servo_sim.study import criteria as crit
from servo_sim.study import engines, store
from servo_sim.study.chunks import (
    ChunkTask,
    base_experiment,
    check_runnable,
    chunk_bounds,
    default_chunk_size,
    run_chunk,
    schema,
)
from servo_sim.study.executors import executor
from servo_sim.study.spec import StudyError, StudySpec, draw_values, parse_spec, spec_from_dict

STUDY_VERSION = 1


@dataclass(frozen=True)
class StudyRequest:
    """A study as the command line gives it (``None``: take it from study.json on resume)."""

    experiment: Path | None
    out: Path
    grid: tuple[str, ...] = ()
    monte_carlo: tuple[str, ...] = ()
    samples: int | None = None
    seed: int | None = None
    duration: float | None = None
    criteria: tuple[str, ...] = ()
    chunk_size: int | None = None
    scheduler: str | None = None
    workers: int | None = None
    resume: bool = False
    overwrite: bool = False
    progress: bool = True


#: Errored sets whose errors study.json lists (all of them are in results.parquet's ``error``).
ERRORS_LISTED = 100


@dataclass(frozen=True)
class StudyResult:
    """What a sweep did: ``passed`` sets met every criterion, ``errored`` could not run (their
    values were invalid); ``errors`` holds ``(set_id, error)`` of the first of those."""

    out: Path
    n_sets: int
    chunks: int
    computed_chunks: int
    wall_time: float
    interrupted: bool
    passed: int | None = None
    errored: int | None = None
    errors: tuple[tuple[int, str], ...] = ()

    @property
    def sets_per_s(self) -> float:
        """Sets per wall-clock second of this invocation's computed chunks (0 if none)."""
        if self.wall_time <= 0 or not self.computed_chunks:
            return 0.0
        return self.n_sets * self.computed_chunks / self.chunks / self.wall_time


def _plan(req: StudyRequest, record: dict[str, Any] | None) -> dict[str, Any]:
    """The study's full description (what study.json holds before anything runs)."""
    if record is not None:
        given = req.experiment is not None and (req.grid or req.monte_carlo)
        if req.experiment is None:
            req = StudyRequest(**{**req.__dict__, "experiment": Path(record["experiment"])})
    if req.experiment is None:
        raise StudyError("an experiment file is needed (or --resume in a study directory)")
    path = req.experiment.resolve()
    if not path.is_file():
        raise StudyError(f"{req.experiment}: no such experiment file")
    overrides = {"duration": req.duration} if req.duration is not None else {}
    if record is not None and not req.duration:
        overrides = record.get("overrides", {})
    base = base_experiment(str(path), tuple(sorted(overrides.items())))
    if record is not None and not given:
        spec = spec_from_dict(base, record["spec"])
    else:
        spec = parse_spec(base, req.grid, req.monte_carlo, req.samples, req.seed)
    criteria = crit.from_experiment(base.raw, str(req.experiment)) + crit.from_cli(req.criteria)
    if record is not None and not req.criteria:
        criteria = crit.from_dicts(record["criteria"])
    chunk_size = (
        req.chunk_size
        or (record or {}).get("chunk_size")
        or default_chunk_size(base.steps, engines.engine_of(base))
    )
    if chunk_size < 1:
        raise StudyError(f"--chunk-size: expected >= 1, got {chunk_size}")
    plan = {
        "version": STUDY_VERSION,
        "experiment": str(path),
        "overrides": overrides,
        "spec": spec.as_dict(),
        "criteria": crit.as_dicts(criteria),
        "n_sets": spec.samples,
        "chunk_size": int(chunk_size),
        "chunks": len(chunk_bounds(spec.samples, chunk_size)),
        "keys": spec.keys,
        "duration": base.duration,
        "controller": base.controllers[0].kind if base.controllers else None,
    }
    if record is not None:
        for key in ("experiment", "overrides", "spec", "criteria", "chunk_size"):
            if record.get(key) != plan[key]:
                raise StudyError(
                    f"--resume: {key} differs from {req.out / store.STUDY_JSON} "
                    f"({plan[key]!r} != {record.get(key)!r})"
                )
    plan["_objects"] = (base, spec, criteria)
    return plan


def _tasks(plan: dict[str, Any]) -> list[ChunkTask]:
    _, spec, criteria = plan["_objects"]
    values = draw_values(spec)
    overrides = tuple(sorted(plan["overrides"].items()))
    return [
        ChunkTask(
            plan["experiment"],
            overrides,
            spec.parameters,
            start,
            {k: v[start:stop] for k, v in values.items()},
            tuple(criteria),
        )
        for start, stop in chunk_bounds(spec.samples, plan["chunk_size"])
    ]


def _peak_rss_mb() -> float:
    """This process's peak resident set size in MB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_chunk_with_rss(task: ChunkTask):
    """:func:`run_chunk` plus the worker's pid and peak RSS (for study.json's worker memory)."""
    import os

    table = run_chunk(task)
    return table, os.getpid(), _peak_rss_mb()


def run_study(req: StudyRequest) -> StudyResult:
    """Run (or resume) a study into ``req.out``.

    Everything that can be refused (the spec, a first set that cannot run, the scheduler) is
    checked before the directory is created or touched.
    """
    out = req.out
    check_output_dir(out, (), overwrite=True, option="--out")  # never into a run or a bag
    record = store.prepare(out, req.resume, req.overwrite) if req.resume else None
    plan = _plan(req, record)
    _, spec, _ = plan["_objects"]
    tasks = _tasks(plan)
    check_runnable(tasks[0])  # a set that cannot run at all fails before any worker
    table_schema = schema(spec.keys)
    done = store.done_chunks(out, len(tasks), table_schema) if req.resume else set()
    if req.resume and (out / store.RESULTS).is_file() and not (out / store.CHUNKS).is_dir():
        done = set(range(len(tasks)))
    todo = [i for i in range(len(tasks)) if i not in done]
    record_out = {k: v for k, v in plan.items() if not k.startswith("_")}
    record_out.update(record or {})
    record_out.update(status="running", versions=versions())
    workers: dict[str, float] = dict(record_out.get("worker_peak_rss_mb", {}))
    started = time.perf_counter()
    computed, interrupted = 0, False
    done_at: list[tuple[float, int]] = []
    if todo:
        with executor(req.scheduler, req.workers) as (pool, where):
            if not req.resume:
                store.prepare(out, False, req.overwrite)
            record_out["executor"] = {
                "kind": where.kind,
                "workers": where.workers,
                "address": where.address,
            }
            store.write_record(out, record_out)
            started = time.perf_counter()
            bar = tqdm(
                total=spec.samples,
                initial=sum(tasks[i].size for i in done),
                unit="set",
                disable=not req.progress,
                file=sys.stderr,
                dynamic_ncols=True,
            )
            computed, interrupted = _collect(out, pool, tasks, todo, workers, bar, done_at)
            bar.close()
    wall = time.perf_counter() - started
    record_out["worker_peak_rss_mb"] = workers
    passed = errored = None
    errors: list[tuple[int, str]] = []
    if interrupted:
        record_out["status"] = "interrupted"
    else:
        if (out / store.CHUNKS).is_dir():
            store.merge(out, len(tasks), table_schema)
        results = store.read_results(out)
        passed = int(np.count_nonzero(results.column("passed").to_numpy(zero_copy_only=False)))
        errored, errors = errored_sets(results)
        record_out.update(
            status="complete",
            passed=passed,
            errored=errored,
            errors=[{"set_id": i, "error": e} for i, e in errors],
            engines=engine_counts(results),
        )
    rate = (
        sum(tasks[i].size for i in todo) / wall if todo and wall > 0 and not interrupted else None
    )
    record_out.setdefault("runs", []).append(
        {
            "computed_chunks": computed,
            "wall_time": wall,
            "interrupted": interrupted,
            "interrupted_by": termination.name() if interrupted else None,
            "sets_per_s": rate,
            "chunks_done_at": done_at,
        }
    )
    store.write_record(out, record_out)
    return StudyResult(
        out, spec.samples, len(tasks), computed, wall, interrupted, passed, errored, tuple(errors)
    )


def errored_sets(results) -> tuple[int, list[tuple[int, str]]]:
    """How many sets of a results table have an error, and ``(set_id, error)`` of the first
    :data:`ERRORS_LISTED` of them."""
    error = results.column("error")
    rows = np.flatnonzero(error.is_valid().to_numpy(zero_copy_only=False))
    ids = results.column("set_id").take(rows[:ERRORS_LISTED]).to_pylist()
    texts = error.take(rows[:ERRORS_LISTED]).to_pylist()
    return len(rows), list(zip(ids, texts, strict=True))


def engine_counts(results) -> dict[str, int]:
    """How many sets of a results table each engine ran (``batch``, ``scalar``)."""
    ran = results.column("engine").to_pylist()
    return {name: ran.count(name) for name in (engines.BATCH, engines.SCALAR)}


#: s between two looks at Ctrl-C while the study loop waits for chunks.
POLL_PERIOD = 0.1


@contextmanager
def _ctrl_c_presses() -> Iterator[list[float]]:
    """Ctrl-C (and SIGTERM, SIGHUP: :mod:`servo_sim.termination`) as entries in a list the study
    loop polls, instead of a KeyboardInterrupt.

    An exception raised asynchronously inside concurrent.futures.wait() (between the condition
    locks it takes one by one) leaves a future's lock held; the pool's result thread then
    blocks on it, and the sweep waited forever for chunks whose results were computed. Off the
    main thread nothing changes; a signal ignored (SIGINT in a background job, SIGHUP under
    nohup) stays ignored.
    """
    presses: list[float] = []
    with termination.flagged(lambda signum: presses.append(time.monotonic())):
        yield presses


def _collect(out: Path, pool, tasks, todo, workers, bar, done_at) -> tuple[int, bool]:
    """Submit the missing chunks and keep each as it finishes; (chunks kept, interrupted).

    On Ctrl-C the chunks not yet started are cancelled and the running ones are waited for and
    kept (a second Ctrl-C abandons them).
    """
    futures: dict[Future, int] = {pool.submit(run_chunk_with_rss, tasks[i]): i for i in todo}
    pending = set(futures)
    computed = 0
    t0 = time.perf_counter()

    def keep(finished: set[Future]) -> None:
        nonlocal computed
        for f in finished:
            computed += _keep(out, f, futures[f], workers)
            bar.update(tasks[futures[f]].size)
            done_at.append((time.perf_counter() - t0, tasks[futures[f]].size))

    with _ctrl_c_presses() as presses:
        while pending and not presses:
            finished, pending = wait(pending, timeout=POLL_PERIOD, return_when=FIRST_COMPLETED)
            keep(finished)
        if not presses:
            return computed, False
        running = {f for f in pending if not f.cancel()}
        while running and len(presses) < 2:
            finished, running = wait(running, timeout=POLL_PERIOD)
            keep(finished)
    return computed, True


def _keep(out: Path, future: Future, index: int, workers: dict[str, float]) -> int:
    table, pid, rss = future.result()
    store.write_chunk(out, index, table)
    workers[str(pid)] = max(workers.get(str(pid), 0.0), rss)
    return 1


__all__ = ["StudyRequest", "StudyResult", "StudySpec", "run_study"]

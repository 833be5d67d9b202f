"""Section 8: ``servo-sim sweep`` studies on 1 and 2 local workers and a loopback Dask cluster.

An ARSMC Monte-Carlo over the true load inertia and k_s (0.1 s of the real motor at 10 kHz, 1000
steps per set), N = 1e3, 1e4, 1e5 sets, every configuration at every N side by side, against the
single-core batch: the same chunks run one after the other in this process with no executor.
Every study's results.parquet is compared byte for byte with the default executor's. Per-chunk
overhead is the intercept of a linear fit of chunk time over chunk size; a set's cost is split
into set-up, stepping and metrics (array path) against the per-set path on one chunk; memory is
each worker's peak RSS as study.json records it; the load average is recorded with every study
(the machine may be shared). One command re-runs just this section:
``OPENBLAS_NUM_THREADS=1 .venv/bin/python -m bench.runner --only study``.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import BENCH_DIR, EXPERIMENTS, Row, Section, fmt_time
from motor_sim import model_cache
from servo_sim.sim.batch import run_plan
from servo_sim.study import fast_sets, store
from servo_sim.study.batch_metrics import batch_metrics
from servo_sim.study.chunks import (
    ChunkTask,
    _run_chunk_per_set,
    base_experiment,
    default_chunk_size,
    run_chunk,
)
from servo_sim.study.loopback import loopback_cluster
from servo_sim.study.runner import StudyRequest, run_study
from servo_sim.study.spec import draw_values, parse_spec

EXPERIMENT = EXPERIMENTS / "arsmc_motor.yaml"
DURATION = 0.1
MC = ("plant.model.load_inertia=uniform(0,0.004)", "controllers.0.gains.k_s=uniform(30,70)")
#: The chunk size servo-sim sweep takes by default for these sets (0.1 s at 10 kHz: 1000 steps),
#: so the rates are those of the command users run.
CHUNK = default_chunk_size(1000)
SIZES_VARIABLE = "SERVO_SIM_BENCH_STUDY_SIZES"
CONFIGS = ("w1", "w2", "dask")
#: Bumped when what a set costs changes (entries of other versions are not merged).
VERSION = 3


def _request(out: Path, n: int, **kw) -> StudyRequest:
    return StudyRequest(experiment=EXPERIMENT, out=out, monte_carlo=MC, samples=n, seed=1,
                        duration=DURATION, chunk_size=CHUNK, progress=False, **kw)  # fmt: skip


def _tasks(n: int, chunk: int, seed: int = 1) -> list[ChunkTask]:
    overrides = (("duration", DURATION),)
    base = base_experiment(str(EXPERIMENT), overrides)
    spec = parse_spec(base, monte_carlo=MC, samples=n, seed=seed)
    values = draw_values(spec)
    return [ChunkTask(str(EXPERIMENT), overrides, spec.parameters, s,
                      {k: v[s : s + chunk] for k, v in values.items()}, ())
            for s in range(0, n, chunk)]  # fmt: skip


def _single_core(n: int) -> float:
    """Sets/s of the chunks run one after the other in this process (no executor)."""
    tasks = _tasks(n, CHUNK)
    t0 = time.perf_counter()
    for task in tasks:
        run_chunk(task)
    return n / (time.perf_counter() - t0)


def _chunk_overhead() -> dict[str, float]:
    """Linear fit of one chunk's time (best of 5: the machine is shared) over its size: the
    intercept is the cost per chunk."""
    sizes = [2, 25, 100, 250]
    times = []
    for size in sizes:
        task = _tasks(size, size)[0]
        run_chunk(task)  # warm caches
        samples = []
        for _ in range(5):
            t0 = time.perf_counter()
            run_chunk(task)
            samples.append(time.perf_counter() - t0)
        times.append(min(samples))
    slope, intercept = np.polyfit(sizes, times, 1)
    return {"sizes": sizes, "times": times, "per_set": float(slope), "per_chunk": float(intercept)}


def _per_set_costs() -> dict[str, float]:
    """CPU seconds per set of one chunk's set-up, stepping and metrics (array path), and of
    the same chunk on the per-set path (one Experiment per set, compute_metrics per set);
    best of 3 of process time, which a shared machine disturbs less than wall time."""
    task = _tasks(CHUNK, CHUNK)[0]
    base = base_experiment(task.experiment, task.overrides)

    def best(fn, repeats: int = 3):
        times, out = [], None
        for _ in range(repeats):
            t0 = time.process_time()
            out = fn()
            times.append(time.process_time() - t0)
        return min(times) / CHUNK, out

    setup, prepared = best(lambda: fast_sets.prepare(base, task.params, task.values))
    stepping, batch = best(lambda: run_plan(prepared.plan))
    metrics, _ = best(lambda: batch_metrics(batch, prepared.plan.kind, prepared.run_infos, None))
    chunk, _ = best(lambda: run_chunk(task))
    # New values each time and an empty model cache, as in a study (all of whose sets are new):
    # the per-set path derives each set's equations and writes them to the cache.
    fresh = iter(_tasks(CHUNK, CHUNK, seed=seed)[0] for seed in (2, 3))
    previous = os.environ.get(model_cache.CACHE_ENV)
    with tempfile.TemporaryDirectory() as cache:
        os.environ[model_cache.CACHE_ENV] = cache
        try:
            per_set, _ = best(lambda: _run_chunk_per_set(next(fresh), base), repeats=2)
        finally:
            if previous is None:
                os.environ.pop(model_cache.CACHE_ENV, None)
            else:
                os.environ[model_cache.CACHE_ENV] = previous
    return {"setup": setup, "stepping": stepping, "metrics": metrics, "chunk": chunk,
            "per_set_path": per_set, "steps": base.steps}  # fmt: skip


def _study(out: Path, n: int, **kw) -> dict[str, Any]:
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    result = run_study(_request(out, n, **kw))
    wall = time.perf_counter() - t0
    record = store.read_record(out)
    rss = list(record.get("worker_peak_rss_mb", {}).values())
    done = record["runs"][-1]["chunks_done_at"]
    workers = record["executor"]["workers"]
    # Steady rate: the sets of the chunks after each worker's first, over the time they took.
    steady = None
    if len(done) > workers:
        sets = sum(size for _, size in done[workers:])
        steady = sets / (done[-1][0] - done[workers - 1][0])
    where = "dask" if kw.get("scheduler") else f"{kw.get('workers')} worker(s)"
    load_after = os.getloadavg()[0]
    print(f"bench study: N = {n} on {where}: {n / wall:.0f} sets/s in {wall:.1f} s, load "
          f"{load_before[0]:.1f} -> {load_after:.1f}", file=sys.stderr, flush=True)  # fmt: skip
    return {"wall": wall, "sets_per_s": n / wall, "steady_sets_per_s": steady,
            "first_chunks_s": done[workers - 1][0] if len(done) >= workers else None,
            "chunks": result.chunks, "worker_peak_rss_mb": rss,
            "load_average": [list(load_before), list(os.getloadavg())],
            "bytes": (out / store.RESULTS).read_bytes()}  # fmt: skip


def _fmt(value: float | None, spec: str = ".0f") -> str:
    return "-" if value is None else format(value, spec)


def _load(e: dict[str, Any]) -> str:
    """The 1-minute load averages before the first and after the last study of an N."""
    loads = [e.get(f"load_average_{c}") for c in CONFIGS if e.get(f"load_average_{c}")]
    if not loads:
        return "-"
    return f"{loads[0][0][0]:.1f} -> {loads[-1][1][0]:.1f}"


def _row(n: int, e: dict[str, Any]) -> Row:
    """A table row from one N's raw entry (configurations not measured at this N are '-')."""
    rate = {c: e.get(f"sets_per_s_{c}") for c in CONFIGS}
    steady = {c: e.get(f"steady_sets_per_s_{c}") for c in CONFIGS}
    rss = {c: max(e.get(f"worker_peak_rss_mb_{c}") or [0.0]) for c in CONFIGS}
    ratio = []
    if e.get("speedup_w2_over_w1") is not None:
        ratio.append(f"2 workers {e['speedup_w2_over_w1']:.2f}x 1 worker (efficiency "
                     f"{e['efficiency_w2']:.0%}; after start-up "
                     f"{_fmt(e.get('steady_speedup_w2_over_w1'), '.2f')}x)")  # fmt: skip
    if rate["dask"] and rate["w1"]:
        ratio.append(f"Dask {rate['dask'] / rate['w1']:.2f}x 1 worker")
    if e.get("single_core_sets_per_s") and rate["w1"]:
        ratio.append(f"1 worker {rate['w1'] / e['single_core_sets_per_s']:.2f}x single-core")
    return Row(
        f"N = {n}: 1 / 2 local workers / Dask (scheduler + 2 workers)"
        + (f" [{e['measured_at']}; load {_load(e)}]" if e.get("measured_at") else ""),
        " / ".join(_fmt(rate[c]) for c in CONFIGS)
        + " sets/s (after start-up: "
        + " / ".join(_fmt(steady[c]) for c in CONFIGS)
        + ")",
        f"single-core batch {_fmt(e.get('single_core_sets_per_s'))} sets/s",
        "; ".join(ratio) or "-",
        f"Parquet identical across executors: {e['identical_parquet']}; worker peak RSS "
        + " / ".join(f"{rss[c]:.0f}" for c in CONFIGS)
        + " MB",
    )


def _previous() -> dict[str, Any]:
    """Raw entries of an earlier run of this section with the same study (to keep sizes not
    re-run, e.g. when only N = 1e5 is re-measured)."""
    path = BENCH_DIR / "results.json"
    if not path.is_file():
        return {}
    raw = json.loads(path.read_text()).get("sections", {}).get("study", {}).get("raw", {})
    same = (raw.get("duration"), raw.get("chunk_size"), raw.get("monte_carlo"),
            raw.get("version")) == (DURATION, CHUNK, list(MC), VERSION)  # fmt: skip
    return {k: v for k, v in raw.items() if k.isdigit()} if same else {}


def run(quick: bool) -> Section:
    sec = Section("study", "8. Studies: servo-sim sweep on 1 and 2 workers and a Dask cluster")
    sizes = [40] if quick else [1000, 10000, 100000]
    chosen = os.environ.get(SIZES_VARIABLE)  # e.g. "100000": re-measure one size only
    if chosen:
        sizes = [int(v) for v in chosen.split(",")]
    raw: dict[str, Any] = {
        "duration": DURATION, "chunk_size": CHUNK, "monte_carlo": list(MC), "version": VERSION
    }  # fmt: skip
    if chosen and not quick:
        raw.update(_previous())
    raw["chunk_overhead"] = _chunk_overhead()
    raw["per_set"] = _per_set_costs()
    raw["cpus"] = os.cpu_count()
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        with loopback_cluster(root / "cluster", workers=2) as address:
            for n in sizes:
                results = {
                    "w1": _study(root / f"w1-{n}", n, workers=1),
                    "w2": _study(root / f"w2-{n}", n, workers=2),
                    "dask": _study(root / f"dask-{n}", n, scheduler=address),
                }
                load = os.getloadavg()
                single = _single_core(n)
                print(f"bench study: N = {n} single-core batch: {single:.0f} sets/s",
                      file=sys.stderr, flush=True)  # fmt: skip
                entry: dict[str, Any] = {
                    "measured_at": stamp,
                    "single_core_sets_per_s": single,
                    "load_average_single_core": [list(load), list(os.getloadavg())],
                    "identical_parquet": len({r["bytes"] for r in results.values()}) == 1,
                }
                for name, r in results.items():
                    entry.update({f"{k}_{name}": v for k, v in r.items() if k != "bytes"})
                one, two = results["w1"], results["w2"]
                entry["speedup_w2_over_w1"] = two["sets_per_s"] / one["sets_per_s"]
                entry["efficiency_w2"] = entry["speedup_w2_over_w1"] / 2
                if one["steady_sets_per_s"] and two["steady_sets_per_s"]:
                    entry["steady_speedup_w2_over_w1"] = (
                        two["steady_sets_per_s"] / one["steady_sets_per_s"]
                    )
                raw[str(n)] = entry
                for name in results:
                    shutil.rmtree(root / f"{name}-{n}", ignore_errors=True)
    measured = sorted((k for k in raw if k.isdigit()), key=int)
    sec.rows = [_row(int(n), raw[n]) for n in measured]
    sec.raw = raw
    ov, cost = raw["chunk_overhead"], raw["per_set"]
    sec.notes.append(
        f"ARSMC on the real motor, {DURATION:g} s ({cost['steps']} steps at 10 kHz) per set, true "
        f"load inertia and k_s drawn uniformly, chunks of {CHUNK} sets, on {raw['cpus']} cores. "
        "Rates are sets over the wall time of run_study, including the workers' start "
        "(spawned processes import numpy, scipy, python-control: a few seconds, which dominates "
        "at N = 1e3); 'after start-up' counts the sets of the chunks after each worker's first "
        "over the time they took (study.json's chunks_done_at). The single-core batch runs the "
        "same chunks in the benchmark's process without an executor. 'load' is the 1-minute "
        "load average before the first and after the last study of that N: above 2 on these 2 "
        "cores other processes took CPU from the workers, and 2 workers cannot reach 2x."
    )
    sec.notes.append(
        f"A set's CPU cost (one chunk of {CHUNK}, best of 3): set-up "
        f"{fmt_time(cost['setup'])}, stepping {fmt_time(cost['stepping'])}, metrics "
        f"{fmt_time(cost['metrics'])}; the whole chunk {fmt_time(cost['chunk'])} a set against "
        f"{fmt_time(cost['per_set_path'])} on the per-set path (an Experiment, derived equations "
        f"and compute_metrics per set): {cost['per_set_path'] / cost['chunk']:.1f}x. The sets are "
        "set up and measured as arrays (servo_sim.study.fast_sets, batch_metrics) with the "
        "per-set path's numbers bit for bit (tests/test_study_fast.py). Per chunk: "
        f"{fmt_time(ov['per_chunk'])} fixed cost plus {fmt_time(ov['per_set'])} per set (wall "
        f"time, linear fit over chunk sizes {ov['sizes']}); the fixed cost is the step loop's "
        "per-step numpy calls, which larger chunks share among more sets."
    )
    flat = []
    for c in CONFIGS:
        peaks = [max(raw[n].get(f"worker_peak_rss_mb_{c}") or [0.0]) for n in measured]
        if len(peaks) > 1 and peaks[0]:
            flat.append(f"{c} {peaks[0]:.0f} -> {peaks[-1]:.0f} MB")
    sec.notes.append(
        "Memory: a worker holds one chunk's traces at a time (17 float64 rows per set and step), "
        "so its peak RSS depends on the chunk size and duration, not on N"
        + (f" (peak RSS from the smallest to the largest N: {', '.join(flat)})" if flat else "")
        + "; the driver holds the parameter values (8 bytes per set and key) and one row per "
        "finished set."
    )
    return sec

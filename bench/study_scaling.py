"""Section 8: ``servo-sim sweep`` studies on 1 and 2 local workers and a loopback Dask cluster.

An ARSMC Monte-Carlo over the true load inertia and k_s (0.1 s of the real motor, 100 steps per
set), N = 1e3, 1e4, 1e5 sets, against the single-core batch: the same chunks run one after the
other in this process with no executor. Every study's results.parquet is compared byte for byte
with the default executor's. Per-chunk overhead is the intercept of a linear fit of chunk time
over chunk size; memory is each worker's peak RSS as study.json records it.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import BENCH_DIR, EXPERIMENTS, Row, Section, fmt_time
from servo_sim.study import store
from servo_sim.study.chunks import ChunkTask, base_experiment, run_chunk
from servo_sim.study.loopback import loopback_cluster
from servo_sim.study.runner import StudyRequest, run_study
from servo_sim.study.spec import draw_values, parse_spec

EXPERIMENT = EXPERIMENTS / "arsmc_motor.yaml"
DURATION = 0.1
MC = ("plant.model.load_inertia=uniform(0,0.004)", "controllers.0.gains.k_s=uniform(30,70)")
CHUNK = 250
SIZES_VARIABLE = "SERVO_SIM_BENCH_STUDY_SIZES"
ALL_VARIABLE = "SERVO_SIM_BENCH_STUDY_ALL"
CONFIGS = ("w1", "w2", "dask")


def _request(out: Path, n: int, **kw) -> StudyRequest:
    return StudyRequest(experiment=EXPERIMENT, out=out, monte_carlo=MC, samples=n, seed=1,
                        duration=DURATION, chunk_size=CHUNK, progress=False, **kw)  # fmt: skip


def _tasks(n: int, chunk: int) -> list[ChunkTask]:
    overrides = (("duration", DURATION),)
    base = base_experiment(str(EXPERIMENT), overrides)
    spec = parse_spec(base, monte_carlo=MC, samples=n, seed=1)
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


def _study(out: Path, n: int, **kw) -> dict[str, Any]:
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
    return {"wall": wall, "sets_per_s": n / wall, "steady_sets_per_s": steady,
            "first_chunks_s": done[workers - 1][0] if len(done) >= workers else None,
            "chunks": result.chunks, "worker_peak_rss_mb": rss,
            "bytes": (out / store.RESULTS).read_bytes()}  # fmt: skip


def _fmt(value: float | None, spec: str = ".0f") -> str:
    return "-" if value is None else format(value, spec)


def _row(n: int, e: dict[str, Any]) -> Row:
    """A table row from one N's raw entry (configurations not measured at this N are '-')."""
    rate = {c: e.get(f"sets_per_s_{c}") for c in CONFIGS}
    steady = {c: e.get(f"steady_sets_per_s_{c}") for c in CONFIGS}
    rss = [v for c in CONFIGS for v in e.get(f"worker_peak_rss_mb_{c}", [])]
    ratio = []
    if e.get("speedup_w2_over_w1") is not None:
        ratio.append(f"2 workers {e['speedup_w2_over_w1']:.2f}x 1 worker (efficiency "
                     f"{e['efficiency_w2']:.0%}; after start-up "
                     f"{_fmt(e.get('steady_speedup_w2_over_w1'), '.2f')}x)")  # fmt: skip
    if e.get("single_core_sets_per_s") and rate["w2"]:
        ratio.append(f"2 workers after start-up {_fmt(steady['w2'])} vs single-core "
                     f"{e['single_core_sets_per_s']:.0f}")  # fmt: skip
    if rate["dask"] and rate["w2"]:
        ratio.append(f"Dask {rate['dask'] / rate['w2']:.2f}x 2 local workers")
    return Row(
        f"N = {n}: 1 / 2 local workers / Dask (scheduler + 2 workers)"
        + (f" [{e['measured_at']}]" if e.get("measured_at") else ""),
        " / ".join(_fmt(rate[c]) for c in CONFIGS) + " sets/s (after start-up: "
        + " / ".join(_fmt(steady[c]) for c in CONFIGS) + ")",
        f"single-core batch {_fmt(e.get('single_core_sets_per_s'))} sets/s",
        "; ".join(ratio) or "-",
        f"Parquet identical across executors: {e['identical_parquet']}; worker peak RSS "
        f"{max(rss):.0f} MB" if rss else "-",
    )


def _previous() -> dict[str, Any]:
    """Raw entries of an earlier run of this section with the same study (to keep sizes not
    re-run, e.g. when only N = 1e5 is re-measured)."""
    path = BENCH_DIR / "results.json"
    if not path.is_file():
        return {}
    raw = json.loads(path.read_text()).get("sections", {}).get("study", {}).get("raw", {})
    same = (raw.get("duration"), raw.get("chunk_size"), raw.get("monte_carlo")) == (
        DURATION, CHUNK, list(MC))
    return {k: v for k, v in raw.items() if k.isdigit()} if same else {}


def run(quick: bool) -> Section:
    sec = Section("study", "8. Studies: servo-sim sweep on 1 and 2 workers and a Dask cluster")
    sizes = [40] if quick else [1000, 10000, 100000]
    chosen = os.environ.get(SIZES_VARIABLE)  # e.g. "100000": re-measure one size only
    if chosen:
        sizes = [int(v) for v in chosen.split(",")]
    raw: dict[str, Any] = {"duration": DURATION, "chunk_size": CHUNK, "monte_carlo": list(MC)}
    if chosen and not quick:
        raw.update(_previous())
    raw["chunk_overhead"] = _chunk_overhead()
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        with loopback_cluster(root / "cluster", workers=2) as address:
            for n in sizes:
                # At 1e5 only the two parallel executors run (1 worker and the single-core
                # batch scale linearly, measured at 1e3 and 1e4); ALL_VARIABLE runs all four.
                every = n < 100000 or bool(os.environ.get(ALL_VARIABLE))
                results = {}
                if every:
                    results["w1"] = _study(root / f"w1-{n}", n, workers=1)
                results["w2"] = _study(root / f"w2-{n}", n, workers=2)
                results["dask"] = _study(root / f"dask-{n}", n, scheduler=address)
                entry: dict[str, Any] = {
                    "measured_at": stamp,
                    "single_core_sets_per_s": _single_core(n) if every else None,
                    "identical_parquet": len({r["bytes"] for r in results.values()}) == 1,
                }
                for name, r in results.items():
                    entry.update({f"{k}_{name}": v for k, v in r.items() if k != "bytes"})
                if "w1" in results:
                    one, two = results["w1"], results["w2"]
                    entry["speedup_w2_over_w1"] = two["sets_per_s"] / one["sets_per_s"]
                    entry["efficiency_w2"] = entry["speedup_w2_over_w1"] / 2
                    if one["steady_sets_per_s"] and two["steady_sets_per_s"]:
                        entry["steady_speedup_w2_over_w1"] = (
                            two["steady_sets_per_s"] / one["steady_sets_per_s"]
                        )
                raw[str(n)] = entry
                shutil.rmtree(root / f"w1-{n}", ignore_errors=True)
    sec.rows = [_row(int(n), raw[n]) for n in sorted((k for k in raw if k.isdigit()), key=int)]
    sec.raw = raw
    ov = raw["chunk_overhead"]
    sec.notes.append(
        f"ARSMC on the real motor, {DURATION:g} s ({int(DURATION * 1000)} steps) per set, true "
        f"load inertia and k_s drawn uniformly, chunks of {CHUNK} sets. Rates are sets over the "
        "wall time of run_study, including the workers' start (spawned processes import numpy, "
        "scipy, python-control: a few seconds, which dominates at N = 1e3); 'after start-up' "
        "counts the sets of the chunks after each worker's first over the time they took "
        "(study.json's chunks_done_at). The single-core "
        "batch runs the same chunks in the benchmark's process without an executor."
    )
    sec.notes.append(
        f"Per chunk: {fmt_time(ov['per_chunk'])} fixed cost plus {fmt_time(ov['per_set'])} per "
        f"set (linear fit over chunk sizes {ov['sizes']}); a set's cost is mostly its own "
        "plant set-up (model values validated, equations derived, initial state solved) and its "
        "metrics, not the stepping, so the rate hardly depends on the chunk size above ~100."
    )
    sec.notes.append(
        "Memory: a worker holds one chunk's traces at a time (17 float64 rows per set and step), "
        "so its peak RSS depends on the chunk size and duration, not on N; the driver holds "
        "the parameter values (8 bytes per set and key) and one row per finished set."
    )
    return sec

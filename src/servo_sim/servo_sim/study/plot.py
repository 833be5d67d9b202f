"""``servo-sim study-plot DIR``: robustness maps, histograms and the worst cases of a study.

A grid over two or more keys gives a map of the metric over the first two (the worst value
over any further keys) with the failing region hatched; a Monte-Carlo study (or a one-key grid)
gives the metric's histogram and its scatter over each key, passing and failing sets in two
colours. ``worst_cases.csv`` lists the sets with the largest metric, each with the command
that replays it as a single run with its bag.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from servo_sim.analysis.metrics import METRIC_UNITS
from servo_sim.results.outputs import check_output_dir
from servo_sim.study import store
from servo_sim.study.criteria import LABEL_METRICS
from servo_sim.study.spec import StudyError

WORST_CASES = "worst_cases.csv"


def _column(table, name: str) -> np.ndarray:
    values = table.column(name).to_numpy(zero_copy_only=False)
    return np.array([math.nan if v is None else v for v in values], dtype=float)


def _label(metric: str) -> str:
    unit = METRIC_UNITS.get(metric, "")
    return f"{metric} [{unit}]" if unit else metric


def _map(out: Path, keys, table, metric, passed) -> Path:
    x, y, z = (_column(table, k) for k in (keys[0], keys[1], metric))
    xs, ys = np.unique(x), np.unique(y)
    grid = np.full((len(ys), len(xs)), np.nan)
    ok = np.ones_like(grid, dtype=bool)
    for xi, yi, zi, pi in zip(
        np.searchsorted(xs, x), np.searchsorted(ys, y), z, passed, strict=True
    ):
        grid[yi, xi] = np.fmax(grid[yi, xi], zi)
        ok[yi, xi] &= bool(pi)
    fig, ax = plt.subplots(figsize=(7, 5))
    mesh = ax.pcolormesh(xs, ys, grid, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=_label(metric))
    if not ok.all():
        ax.contourf(xs, ys, (~ok).astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
        ax.plot([], [], color="k", label="fails the criteria (hatched)")
        ax.legend(loc="upper right")
    ax.set_xlabel(keys[0])
    ax.set_ylabel(keys[1])
    ax.set_title(f"{metric}: worst over the other keys" if len(keys) > 2 else metric)
    path = out / f"map_{metric}.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _histogram(out: Path, table, metric, passed) -> Path:
    z = _column(table, metric)
    fig, ax = plt.subplots(figsize=(7, 4))
    finite = np.isfinite(z)
    bins = np.histogram_bin_edges(z[finite], bins=40) if finite.any() else 10
    ax.hist(z[finite & passed], bins=bins, color="tab:green", alpha=0.7, label="passes")
    ax.hist(z[finite & ~passed], bins=bins, color="tab:red", alpha=0.7, label="fails")
    ax.set_xlabel(_label(metric))
    ax.set_ylabel("sets")
    ax.set_title(f"{metric} over {len(z)} sets ({np.count_nonzero(passed)} pass)")
    ax.legend()
    path = out / f"hist_{metric}.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _scatter(out: Path, key: str, table, metric, passed) -> Path:
    x, z = _column(table, key), _column(table, metric)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.scatter(x[passed], z[passed], s=6, color="tab:green", label="passes")
    ax.scatter(x[~passed], z[~passed], s=6, color="tab:red", label="fails")
    ax.set_xlabel(key)
    ax.set_ylabel(_label(metric))
    ax.legend()
    path = out / f"scatter_{metric}_{key}.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def worst_cases(study: Path, table, keys, metric: str, count: int) -> list[dict]:
    """The ``count`` sets with the largest metric (sets without a value first)."""
    z = _column(table, metric)
    order = np.argsort(np.where(np.isnan(z), np.inf, z), kind="stable")[::-1][:count]
    rows = []
    for i in order:
        row = table.slice(int(i), 1).to_pylist()[0]
        rows.append(
            {
                "set_id": row["set_id"],
                **{k: row[k] for k in keys},
                metric: row[metric],
                "passed": row["passed"],
                "failed": row["failed"] or row["error"] or "",
                "replay": f"servo-sim sweep {study} --replay-set {row['set_id']}",
            }
        )
    return rows


def figure_names(record: dict, metric: str) -> list[str]:
    """The files :func:`plot_study` writes for a study (``record``: its study.json)."""
    keys = record["keys"]
    if record["spec"]["mode"] == "grid" and len(keys) >= 2:
        names = [f"map_{metric}.png"]
    else:
        names = [f"hist_{metric}.png", *(f"scatter_{metric}_{k}.png" for k in keys)]
    return [*names, WORST_CASES]


def plot_study(
    study: Path, out: Path | None, metric: str | None, worst: int = 5, overwrite: bool = False
) -> list[Path]:
    """Write the study's figures and worst_cases.csv; returns their paths.

    Every file is checked before any is written: never into a run's or a study's own files, an
    existing one replaced only with ``overwrite``.
    """
    record = store.read_record(study)
    table = store.read_results(study)
    keys = record["keys"]
    if metric is None:
        metric = record["criteria"][0]["metric"] if record["criteria"] else "iae"
    if metric not in METRIC_UNITS or metric in LABEL_METRICS:
        raise StudyError(f"--metric {metric!r}: not a numeric metric of the study")
    out = check_output_dir(out or study / "plots", figure_names(record, metric), overwrite, "--out")
    out.mkdir(parents=True, exist_ok=True)
    passed = table.column("passed").to_numpy(zero_copy_only=False).astype(bool)
    paths = []
    if record["spec"]["mode"] == "grid" and len(keys) >= 2:
        paths.append(_map(out, keys, table, metric, passed))
    else:
        paths.append(_histogram(out, table, metric, passed))
        paths += [_scatter(out, k, table, metric, passed) for k in keys]
    rows = worst_cases(study, table, keys, metric, worst)
    path = out / WORST_CASES
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["set_id"])
        writer.writeheader()
        writer.writerows(rows)
    paths.append(path)
    return paths

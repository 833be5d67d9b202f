"""Recorded runs as analysis inputs: a bag, its exported table and its ``run.json``.

``servo-sim plot``, ``metrics`` and ``reproduce`` accept a run directory (``DIR``, holding
``bag/`` and ``run.json``) or its bag (``DIR/bag``); a bag without ``run.json`` still loads.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from servo_sim.analysis.export import build_table
from servo_sim.analysis.metrics import compute_metrics
from servo_sim.recording.bag_reader import BagError, RunData, read_bag
from servo_sim.results.outputs import SUMMARY_JSON
from servo_sim.results.rundir import RUN_JSON, write_json_atomic


@dataclass(frozen=True)
class LoadedRun:
    """One run: its directory, its per-step table and what ``run.json`` says about it."""

    path: Path
    bag: Path
    table: dict[str, np.ndarray]
    info: dict[str, Any]
    truncated: bool
    #: The metrics when computed with the run (a worker process returns them with it), so a
    #: caller elsewhere need not compute them again: :func:`run_metrics` takes them.
    metrics: dict[str, Any] | None = None

    @property
    def name(self) -> str:
        """The experiment name and variant, or the directory name."""
        exp = self.info.get("experiment", {})
        name = exp.get("name") or self.path.name
        return f"{name} {exp['variant']}" if exp.get("variant") else name


def load_run(path: str | Path, data: RunData | None = None) -> LoadedRun:
    """Load a run directory or a bag; raises :class:`BagError` naming the file.

    ``data``: the bag's contents when the caller has them in memory (an in-process run just
    written, see :mod:`servo_sim.sim.trace_data`), so the bag is not read back.
    """
    path = Path(path)
    bag = path / "bag" if (path / "bag").is_dir() else path
    run_dir = bag.parent if bag.name == "bag" or (bag.parent / RUN_JSON).is_file() else bag
    if data is None:
        data = read_bag(bag)
    table = build_table(data)
    info: dict[str, Any] = {}
    run_json = run_dir / RUN_JSON
    if run_json.is_file():
        try:
            info = json.loads(run_json.read_text())
        except json.JSONDecodeError as err:
            raise BagError(f"{run_json}: not valid JSON ({err.msg} at line {err.lineno})") from err
    return LoadedRun(path=run_dir, bag=bag, table=table, info=info, truncated=data.truncated)


def run_metrics(run: LoadedRun) -> dict[str, Any]:
    """The run's metrics (see :mod:`servo_sim.analysis.metrics`): those it carries, else
    computed from its table."""
    if run.metrics is not None:
        return run.metrics
    return compute_metrics(run.table, run.info)


def write_summary(run: LoadedRun, metrics: dict[str, Any]) -> Path:
    """Write ``summary.json`` (the run's metrics) beside its bag."""
    path = run.path / SUMMARY_JSON
    write_json_atomic(path, {"run": run.name, "metrics": metrics})
    return path

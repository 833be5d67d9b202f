"""A recorded run as ``control.TimeResponseData`` (what python-control's plots and
``step_info`` take)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import control
import numpy as np

from servo_sim.analysis.loaded_run import LoadedRun, load_run


def time_response(
    run: LoadedRun | str | Path,
    outputs: Sequence[str] = ("theta", "omega"),
    inputs: Sequence[str] = ("voltage",),
) -> control.TimeResponseData:
    """Columns of the run's exported table (``servo-sim export``) as a time response: time
    ``t`` in s, ``outputs`` and ``inputs`` by column name (NaN where a step has no sample)."""
    if not isinstance(run, LoadedRun):
        run = load_run(run)
    table = run.table
    missing = [c for c in (*outputs, *inputs) if c not in table]
    if missing:
        raise ValueError(f"{run.path}: no column {missing[0]!r} (columns: {', '.join(table)})")
    return control.TimeResponseData(
        np.asarray(table["t"], dtype=float),
        np.vstack([np.asarray(table[c], dtype=float) for c in outputs]),
        inputs=np.vstack([np.asarray(table[c], dtype=float) for c in inputs]) if inputs else None,
        output_labels=list(outputs),
        input_labels=list(inputs) or None,
        issiso=len(outputs) == 1 and len(inputs) == 1,
        title=run.name,
        sysname=run.name,
    )

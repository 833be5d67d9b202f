"""Robustness studies: parameter grids and Monte-Carlo sets of any experiment.

``spec`` parses what varies, ``chunks`` runs a chunk of sets (the worker function), ``engines``
says which sets the vectorised batch runs and ``scalar_sets`` runs the others through the
in-process loop, ``executors`` says where chunks run (this machine's cores or a Dask cluster),
``store`` keeps the study directory (study.json, results.parquet, resume), ``runner`` is the
loop, ``plot`` and ``replay`` read a finished study. Imports only go down: nothing here imports
rclpy. The public names load lazily, so ``servo-sim`` commands that are not studies do not
import pyarrow.
"""

from __future__ import annotations

import importlib
from typing import Any

_PUBLIC = {
    "StudyError": "servo_sim.study.spec",
    "StudySpec": "servo_sim.study.spec",
    "draw_values": "servo_sim.study.spec",
    "parse_spec": "servo_sim.study.spec",
    "StudyRequest": "servo_sim.study.runner",
    "StudyResult": "servo_sim.study.runner",
    "run_study": "servo_sim.study.runner",
}
__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

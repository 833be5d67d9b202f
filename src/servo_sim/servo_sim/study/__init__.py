"""Robustness studies: parameter grids and Monte-Carlo sets through the vectorised batch.

``spec`` parses what varies, ``chunks`` runs a chunk of sets (the worker function),
``executors`` says where chunks run (this machine's cores or a Dask cluster), ``store`` keeps
the study directory (study.json, results.parquet, resume), ``runner`` is the loop, ``plot`` and
``replay`` read a finished study. Imports only go down: nothing here imports rclpy.
"""

from servo_sim.study.runner import StudyRequest, StudyResult, run_study
from servo_sim.study.spec import StudyError, StudySpec, draw_values, parse_spec

__all__ = [
    "StudyError",
    "StudyRequest",
    "StudyResult",
    "StudySpec",
    "draw_values",
    "parse_spec",
    "run_study",
]

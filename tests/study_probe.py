"""A function for a spawned study worker that imports only the worker path (not the tests)."""

from __future__ import annotations

import sys

from servo_sim.study.chunks import ChunkTask, run_chunk


def modules_after_a_chunk(task: ChunkTask) -> list[str]:
    """The top-level modules loaded in this process after running ``task``."""
    run_chunk(task)
    return sorted({m.split(".")[0] for m in sys.modules})


def blas_threads_variable() -> str | None:
    """This worker's OPENBLAS_NUM_THREADS (None when unset)."""
    import os

    return os.environ.get("OPENBLAS_NUM_THREADS")

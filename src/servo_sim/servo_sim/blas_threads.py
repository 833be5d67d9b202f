"""One BLAS thread per process, for servo-sim's commands and the processes they start.

This project's matrices are tiny (a 4x4 ``expm`` per model, vectors of a few hundred sets) and
its parallelism is processes (nodes, study workers). OpenBLAS's thread pool only adds
contention: on a loaded 2-core machine one ``expm`` took 2.4 ms instead of 12 us, and a study
chunk ran 11x slower. numpy reads the variable once, when it loads OpenBLAS, so this must run
before numpy is imported; processes started afterwards inherit it. A value the user set wins.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, MutableMapping
from contextlib import contextmanager

#: What OpenBLAS (the BLAS of numpy's and scipy's wheels) reads for its thread count.
VARIABLE = "OPENBLAS_NUM_THREADS"


def pin(env: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    """Set one BLAS thread in ``env`` (default ``os.environ``) unless it is set already."""
    target = os.environ if env is None else env
    target.setdefault(VARIABLE, "1")
    return target


@contextmanager
def pinned_for_children() -> Iterator[None]:
    """``os.environ`` pinned while the block starts processes (a pool), then as it was."""
    was_set = VARIABLE in os.environ
    pin()
    try:
        yield
    finally:
        if not was_set:
            os.environ.pop(VARIABLE, None)

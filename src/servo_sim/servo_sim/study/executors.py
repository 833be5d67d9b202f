"""Where chunks run: this machine's cores (a process pool) or a Dask cluster, one interface.

Both are ``concurrent.futures.Executor`` s (Dask's client hands out one), so the study loop is
the same code for either. Pool workers are *spawned* (a fresh interpreter that imports only the
chunk worker: no rclpy, no inherited ROS state) and ignore SIGINT, SIGTERM and SIGHUP, so
Ctrl-C, ``timeout`` (which signals the whole process group too) and a closed terminal reach only
the study loop, which then keeps the chunks already running.
"""

from __future__ import annotations

import multiprocessing
import os
import re
import signal
import threading
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import resource_tracker

from servo_sim import blas_threads, termination
from servo_sim.study.spec import StudyError

_ADDRESS = re.compile(r"^tcp://[^\s:/]+:\d{1,5}$")
#: Seconds to wait for a Dask scheduler to answer before giving up.
CONNECT_TIMEOUT = 5.0


@dataclass(frozen=True)
class Where:
    """What ran the chunks (recorded in study.json)."""

    kind: str
    workers: int
    address: str | None = None


def _ignore_sigint() -> None:
    """A worker's initializer: SIGINT, SIGTERM and SIGHUP are for the study loop only."""
    for sig in termination.SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def _started() -> None:
    """A no-op task: submitting one spawns a pool worker."""


@contextmanager
def _signals_held() -> Iterator[None]:
    """Processes started in the block never see SIGINT, SIGTERM or SIGHUP, and this one loses none.

    The three are blocked in this thread for the block: a process started meanwhile inherits
    the mask, so a signal reaches it only as pending until its initializer ignores it (which
    drops it), also while it imports its modules; a terminal's Ctrl-C (sent to the whole process
    group) in those seconds killed a worker and broke the pool, and SIGHUP killed the
    multiprocessing resource tracker. Here the signals stay pending and arrive when the block
    ends. The resource tracker is started first: starting it unblocks SIGINT and SIGTERM in this
    thread (it blocks them only around its own start), which would expose the workers.
    """
    if threading.current_thread() is not threading.main_thread():
        yield  # the initializer covers the workers
        return
    signal.pthread_sigmask(signal.SIG_BLOCK, termination.SIGNALS)
    try:
        resource_tracker.ensure_running()  # with the three blocked: the tracker keeps SIGHUP so
        signal.pthread_sigmask(signal.SIG_BLOCK, termination.SIGNALS)  # (and it ignores the rest)
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, termination.SIGNALS)


def default_workers() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


@contextmanager
def local(workers: int | None = None) -> Iterator[tuple[Executor, Where]]:
    """A pool of ``workers`` spawned processes (default: one per core)."""
    n = workers or default_workers()
    if n < 1:
        raise StudyError(f"--workers: expected >= 1, got {n}")
    with blas_threads.pinned_for_children():  # workers spawned later (off the main thread) too
        with _signals_held():  # the resource tracker, spawned here, and the n workers
            pool = ProcessPoolExecutor(
                max_workers=n,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_ignore_sigint,
            )
            for _ in range(n):
                pool.submit(_started)
        try:
            yield pool, Where("local processes", n)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def dask(address: str) -> Iterator[tuple[Executor, Where]]:
    """The Dask cluster whose scheduler listens at ``tcp://HOST:PORT``."""
    if not _ADDRESS.match(address):
        raise StudyError(f"--scheduler {address!r}: expected tcp://HOST:PORT")
    from distributed import Client

    try:
        client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise StudyError(f"--scheduler {address}: unreachable ({reason})") from None
    try:
        workers = len(client.scheduler_info().get("workers", {}))
        if workers == 0:
            raise StudyError(f"--scheduler {address}: the cluster has no workers")
        yield client.get_executor(pure=False), Where("dask", workers, address)
    finally:
        client.close()


def executor(scheduler: str | None, workers: int | None):
    """The executor context of the command line's ``--scheduler`` / ``--workers``."""
    if scheduler:
        if workers:
            raise StudyError("--workers is for the local pool; a Dask cluster has its own workers")
        return dask(scheduler)
    return local(workers)

"""What real-time Python loops do to hold a period: no rclpy here, so it is testable and the
idle loop's own jitter (the floor of this machine) can be measured with the same code.

* :func:`prepare` pins the thread to one CPU, locks memory (``mlockall``), freezes and disables
  the garbage collector and raises SCHED_FIFO, each where permitted, and says what it got.
* :func:`wait_until` sleeps (or lets a callback wait, e.g. an executor's ``spin_once``) until
  shortly before an absolute deadline, then spins on the clock for the last ``spin_s``:
  a sleep wakes up late by the scheduler's latency, a spin does not.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import itertools
import os
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from motor_sim.scheduling import process_threads

#: Seconds before a deadline at which waiting turns into spinning on the clock.
SPIN_S = 200e-6
_MCL_CURRENT, _MCL_FUTURE = 1, 2


@dataclass
class Prepared:
    """What :func:`prepare` obtained (each False/None when refused or not asked for)."""

    cpu: int | None = None
    memory_locked: bool = False
    gc_disabled: bool = False
    fifo_priority: int = 0
    refused: list[str] = field(default_factory=list)


def prepare(
    priority: int = 0,
    cpu: int | None = None,
    lock_memory: bool = True,
    process_threads: bool = False,
) -> Prepared:
    """Set up the calling thread for a periodic loop (see the module docstring); with
    ``process_threads`` the process's other threads get SCHED_FIFO one below ``priority``."""
    out = Prepared()
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
            out.cpu = cpu
        except OSError as err:
            out.refused.append(f"CPU affinity {cpu}: {err.strerror}")
    if lock_memory:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            out.memory_locked = True
        else:
            out.refused.append(f"mlockall: {os.strerror(ctypes.get_errno())}")
    gc.collect()
    gc.freeze()  # what exists now is never scanned again
    gc.disable()
    out.gc_disabled = True
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            out.fifo_priority = priority
        except OSError as err:
            out.refused.append(f"SCHED_FIFO {priority}: {err.strerror}")
    if out.fifo_priority and process_threads:
        _raise_other_threads(max(1, priority - 1), out)
    return out


def _raise_other_threads(priority: int, out: Prepared) -> None:
    """SCHED_FIFO ``priority`` for the process's other threads (the DDS threads that take and
    send the loop's messages): a loop thread above the normal scheduler waits on their locks,
    and one of them preempted there by an ordinary process makes the loop late."""
    me = threading.get_native_id()
    for task in process_threads():
        if task == me:
            continue
        try:
            os.sched_setscheduler(task, os.SCHED_FIFO, os.sched_param(priority))
        except ProcessLookupError:
            continue  # ended meanwhile
        except OSError as err:
            out.refused.append(f"SCHED_FIFO {priority} for thread {task}: {err.strerror}")
            return


def release(prepared: Prepared) -> None:
    """Undo what :func:`prepare` changed in the interpreter (the collector)."""
    if prepared.gc_disabled:
        gc.enable()
        gc.unfreeze()


def wait_until(
    deadline: float,
    wait: Callable[[float], None] = time.sleep,
    spin_s: float = SPIN_S,
    clock: Callable[[], float] = time.monotonic,
) -> float:
    """Return at ``deadline`` (``clock`` seconds): ``wait(seconds)`` until ``spin_s`` before it,
    then spin; returns the clock at return (>= deadline)."""
    while True:
        remaining = deadline - clock() - spin_s
        if remaining <= 0.0:
            break
        wait(remaining)
    now = clock()
    while now < deadline:
        now = clock()
    return now


def jitter_us(wake_times: Iterable[float], period: float) -> dict[str, float]:
    """p50/p99/max of |interval between wake-ups - period| in µs, and how many intervals."""
    j = sorted(abs(b - a - period) * 1e6 for a, b in itertools.pairwise(wake_times))
    if not j:
        return {}
    return {"p50": j[len(j) // 2], "p99": j[min(len(j) - 1, int(0.99 * len(j)))], "max": j[-1],
            "n": len(j)}  # fmt: skip


def idle_loop(period: float, steps: int, spin_s: float = SPIN_S) -> list[float]:
    """Wake-up times of an idle loop at absolute deadlines (the floor of a periodic loop)."""
    wake = []
    due = time.monotonic() + period
    for _ in range(steps):
        wake.append(wait_until(due, spin_s=spin_s))
        due += period
    return wake

"""Real-time scheduling of the calling thread (SCHED_FIFO), as ros2/demos' pendulum_control asks
for it. Linux only; refused without CAP_SYS_NICE or an rtprio limit."""

from __future__ import annotations

import os


def set_fifo(priority: int) -> None:
    """Run the calling thread with SCHED_FIFO at ``priority`` (1-99); raises OSError if refused."""
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))


def fifo_permitted() -> bool:
    """Whether this process may use SCHED_FIFO (tried at priority 1, then undone)."""
    try:
        set_fifo(1)
    except OSError:
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


def process_threads() -> list[int]:
    """The native ids of this process's threads (Linux ``/proc/self/task``), so a scheduling
    setting can reach the threads a library started (DDS, BLAS pools) as well."""
    return [int(task) for task in os.listdir("/proc/self/task")]

"""CPU affinity of the loop's processes: the plant and its drivers share one core.

In lockstep the plant and the controller hand each step to each other. On one core that
handoff is a context switch; across cores it is a wake-up of the other core, which on this
2-core VM costs more than the step (BENCHMARKS.md section 3: the 10 s ARSMC run 10-25 %
faster). ``servo-sim run`` picks the core and hands it to those nodes in
``SERVO_SIM_CPU_AFFINITY``; each applies it before rclpy starts its threads, so the DDS
threads follow. The recorder and the reference generator stay free.
"""

from __future__ import annotations

import contextlib
import os
import sys

from motor_sim.scheduling import process_threads

#: Comma-separated CPU ids the node process is bound to (unset or empty: no binding).
AFFINITY_VARIABLE = "SERVO_SIM_CPU_AFFINITY"


def loop_core(domain_id: int) -> int | None:
    """The core for the loop of the run in ``domain_id`` (runs side by side spread over the
    cores this process may use), or None when there is only one."""
    allowed = sorted(os.sched_getaffinity(0))
    if len(allowed) < 2:
        return None
    return allowed[domain_id % len(allowed)]


def apply_from_environment(name: str) -> None:
    """Bind this process to the CPUs in ``SERVO_SIM_CPU_AFFINITY``; a value that cannot be
    applied is reported on stderr and the node runs unbound."""
    text = os.environ.get(AFFINITY_VARIABLE, "").strip()
    if not text:
        return
    try:
        cpus = {int(part) for part in text.split(",")}
        os.sched_setaffinity(0, cpus)
        # threads started at import (BLAS pools) are bound too; those started later inherit it
        for task in process_threads():
            with contextlib.suppress(ProcessLookupError):  # a thread that ended meanwhile
                os.sched_setaffinity(task, cpus)
    except (ValueError, OSError) as err:
        print(f"{name}: {AFFINITY_VARIABLE}={text!r} not applied: {err}", file=sys.stderr)

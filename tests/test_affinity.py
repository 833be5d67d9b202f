"""The loop's processes bind themselves to the core ``servo-sim run`` hands them, thread and all;
a value that cannot be applied leaves the node unbound with a warning."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from motor_sim.ros import affinity

PROBE = (
    "import json, os, threading\n"
    "from motor_sim.ros import affinity\n"
    "affinity.apply_from_environment('probe')\n"
    "t = threading.Thread(target=lambda: None); t.start(); t.join()\n"
    "tasks = [sorted(os.sched_getaffinity(int(t))) for t in os.listdir('/proc/self/task')]\n"
    "print(json.dumps(tasks))\n"
)
ALLOWED = sorted(os.sched_getaffinity(0))


def _probe(value: str | None) -> tuple[list[list[int]], str]:
    env = {k: v for k, v in os.environ.items() if k != affinity.AFFINITY_VARIABLE}
    if value is not None:
        env[affinity.AFFINITY_VARIABLE] = value
    proc = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), proc.stderr


@pytest.mark.skipif(len(ALLOWED) < 2, reason="binding needs two cores to be seen")
def test_every_thread_is_bound_to_the_core_given() -> None:
    core = ALLOWED[-1]
    tasks, err = _probe(str(core))
    assert err == ""
    assert tasks and all(cpus == [core] for cpus in tasks), tasks


def test_unset_leaves_the_process_unbound() -> None:
    tasks, _ = _probe(None)
    assert all(cpus == ALLOWED for cpus in tasks), tasks


@pytest.mark.parametrize("value", ["not-a-cpu", "100000"])
def test_a_value_that_cannot_be_applied_is_reported(value: str) -> None:
    tasks, err = _probe(value)
    assert f"probe: SERVO_SIM_CPU_AFFINITY={value!r} not applied" in err
    assert all(cpus == ALLOWED for cpus in tasks), tasks


def test_runs_side_by_side_get_different_cores() -> None:
    cores = {affinity.loop_core(domain) for domain in range(len(ALLOWED))}
    assert cores == ({None} if len(ALLOWED) < 2 else set(ALLOWED))

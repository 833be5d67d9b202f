"""The real-time loop helpers: waiting turns into spinning before the deadline, the collector is
off in the loop and back after it; jitter statistics of known wake-up times."""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys

import pytest

from motor_sim import realtime_loop as rl
from motor_sim.scheduling import fifo_permitted


class FakeClock:
    """A clock that advances by ``tick`` on every read and by the waited time on a wait."""

    def __init__(self, tick: float = 1e-6) -> None:
        self.t, self.tick, self.waits = 0.0, tick, []

    def __call__(self) -> float:
        self.t += self.tick
        return self.t

    def wait(self, seconds: float) -> None:
        self.waits.append(seconds)
        self.t += seconds * 0.7  # a wait may return early (an executor woken by a message)


def test_wait_until_waits_until_the_spin_margin_then_spins_to_the_deadline() -> None:
    clock = FakeClock()
    end = rl.wait_until(0.010, wait=clock.wait, spin_s=200e-6, clock=clock)
    assert 0.010 <= end < 0.010 + 2e-6
    assert clock.waits and all(w > 0 for w in clock.waits)
    # No wait reaches into the last 200 µs: the deadline itself is met by spinning.
    assert max(clock.waits) <= 0.010 - 200e-6


def test_a_past_deadline_returns_at_once_without_waiting() -> None:
    clock = FakeClock()
    clock.t = 1.0
    assert rl.wait_until(0.5, wait=clock.wait, clock=clock) > 1.0
    assert clock.waits == []


def test_prepare_turns_the_collector_off_and_release_restores_it() -> None:
    assert gc.isenabled()
    prepared = rl.prepare(priority=0, lock_memory=False)
    try:
        assert not gc.isenabled() and prepared.gc_disabled
        assert prepared.fifo_priority == 0 and prepared.cpu is None
    finally:
        rl.release(prepared)
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_jitter_statistics_of_known_wake_ups() -> None:
    period = 1e-3
    wake = [0.0]
    for k in range(1, 201):
        wake.append(wake[-1] + period + (50e-6 if k % 100 == 0 else 0.0))
    j = rl.jitter_us(wake, period)
    assert j["n"] == 200
    assert j["p50"] == pytest.approx(0.0, abs=1e-6)
    assert j["max"] == pytest.approx(50.0, rel=1e-6)
    assert j["p99"] == pytest.approx(50.0, rel=1e-6)  # 2 of 200 intervals are late
    assert rl.jitter_us([0.0], period) == {}


_THREADS = """
import json, os, sys, threading
from motor_sim import realtime_loop as rl
ready, stop = threading.Event(), threading.Event()
ids = []
def worker():
    ids.append(threading.get_native_id()); ready.set(); stop.wait()
t = threading.Thread(target=worker); t.start(); ready.wait()
prepared = rl.prepare(priority=10, lock_memory=False, process_threads=sys.argv[1] == "1")
def policy(tid):
    return [os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority]
print(json.dumps({"main": policy(0), "worker": policy(ids[0]), "refused": prepared.refused}))
stop.set(); t.join()
"""


@pytest.mark.skipif(not fifo_permitted(), reason="SCHED_FIFO is not permitted here")
@pytest.mark.parametrize("process_threads", [False, True])
def test_the_process_threads_follow_the_loop_one_priority_below(process_threads: bool) -> None:
    """The stepping thread waits on the DDS threads' locks: with ``process_threads`` they run
    at SCHED_FIFO one below it (without, they stay on the normal scheduler)."""
    done = subprocess.run(
        [sys.executable, "-c", _THREADS, "1" if process_threads else "0"],
        capture_output=True, text=True, timeout=60, check=True,
    )
    got = json.loads(done.stdout)
    assert got["main"] == [os.SCHED_FIFO, 10] and got["refused"] == []
    assert got["worker"] == ([os.SCHED_FIFO, 9] if process_threads else [os.SCHED_OTHER, 0])

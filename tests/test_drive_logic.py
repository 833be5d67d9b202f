"""The pure logic around the plant and the stepping nodes, without DDS: the command mailbox,
the watchdog, the peer gate, the pacing of the loops and the step collector."""

from __future__ import annotations

import math

import pytest

from motor_sim.drive import CommandMailbox, Deadlines, PeerGate, Watchdog, wait_for
from motor_sim.drive_status import DriveStatus
from motor_sim.plant import PlantError
from motor_sim.step_collector import StepCollector


class FakeClock:
    """A monotonic clock the test advances."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_mailbox_picks_the_active_source_per_step_and_swaps_at_a_boundary():
    box = CommandMailbox("pid_controller", clock=FakeClock())
    box.put("pid_controller", 0, 1.0, current_stamp_ns=0)
    box.put("smc_controller", 0, 2.0, current_stamp_ns=0)
    assert box.command_for(0) == ("pid_controller", 1.0)
    assert box.command_for(1_000_000) is None  # not arrived yet
    box.command_source = "smc_controller"
    assert box.command_for(0) == ("smc_controller", 2.0)
    box.command_source = ""
    assert box.command_for(0) is not None  # any source


def test_mailbox_drops_old_steps_and_late_commands():
    box = CommandMailbox(clock=FakeClock())
    for k in range(3):
        box.put("a", k, float(k), current_stamp_ns=1)
    assert box.pending() == 2  # the command for step 0 came after step 0 was taken
    box.drop_through(1)
    assert box.pending() == 1 and box.command_for(2) == ("a", 2.0)


def test_mailbox_watches_finite_commands_of_accepted_sources_only():
    clock = FakeClock()
    box = CommandMailbox("a", clock=clock)
    clock.now += 2.0
    box.put("b", 0, 1.0, 0)
    box.put("a", 0, math.nan, 0)
    assert box.silent_for() == 2.0 and math.isnan(box.latest)
    box.put("a", 1, 3.0, 0)
    assert box.silent_for() == 0.0 and box.latest == 3.0
    clock.now += 0.5
    box.restart_watch()
    assert box.silent_for() == 0.0


def test_watchdog_reports_each_streak_once_and_counts_every_timeout():
    status = DriveStatus(safe_state="coast")
    dog = Watchdog(status)
    assert dog.command_arrived() is False
    assert [dog.timed_out() for _ in range(3)] == [True, False, False]
    assert status.command_timeouts == 3 and status.safe_active
    assert dog.command_arrived() is True and not status.safe_active
    assert dog.timed_out() is True and status.command_timeouts == 4


def test_peer_gate_waits_for_every_requirement_and_names_the_missing_ones():
    counts = {"joint": 0, "clock": 0}
    gate = PeerGate()
    gate.need("/joint_states subscribers (2)", lambda: counts["joint"], 2)
    gate.need("/clock subscribers (1)", lambda: counts["clock"], 1)
    gate.need("never needed", lambda: 0, 0)
    assert gate.missing() == ["/joint_states subscribers (2)", "/clock subscribers (1)"]
    spins: list[float] = []

    def spin(seconds: float) -> None:
        spins.append(seconds)
        counts["joint"] += 1
        counts["clock"] = 1

    gate.wait(spin, timeout=10.0)
    assert gate.missing() == [] and len(spins) == 2


def test_peer_gate_times_out_with_a_one_line_reason():
    clock = FakeClock()
    gate = PeerGate()
    gate.need("/diagnostics subscriber", lambda: 0, 1)

    def spin(seconds: float) -> None:
        clock.now += seconds

    with pytest.raises(PlantError, match=r"^startup_timeout: still waiting for /diagnostics"):
        gate.wait(spin, timeout=0.05, clock=clock)


def test_wait_for_returns_the_answer_or_none_on_timeout_or_stop():
    clock = FakeClock()
    arrivals = iter([None, None, ("a", 1.0)])

    def spin(seconds: float) -> None:
        assert 0.0 < seconds <= 0.1
        clock.now += seconds

    assert wait_for(lambda: next(arrivals), spin, 1.0, lambda: False, clock) == ("a", 1.0)
    start = clock.now
    assert wait_for(lambda: None, spin, 0.35, lambda: False, clock) is None
    assert clock.now - start == pytest.approx(0.35)
    assert wait_for(lambda: None, spin, 10.0, lambda: True, clock) is None


def test_deadlines_are_absolute_and_count_late_steps():
    clock = FakeClock()
    d = Deadlines(0.01, clock)
    assert d.remaining() == pytest.approx(0.01)
    clock.now += 0.012  # slightly late: taken at once, not counted
    d.take()
    assert d.late_steps == 0 and d.due == pytest.approx(100.02)  # no drift
    clock.now += 0.05  # more than a period late
    d.take()
    assert d.late_steps == 1 and d.due == pytest.approx(100.03)


def test_step_collector_answers_complete_steps_in_stamp_order():
    c = StepCollector()
    c.require("state")
    c.require("reference")
    assert c.offer("reference", 2, "r2") is False
    assert c.offer("state", 1, "s1") is False
    assert c.offer("state", 2, "s2") is True
    assert c.offer("reference", 1, "r1") is True
    assert c.take() == [
        (1, {"state": "s1", "reference": "r1"}),
        (2, {"reference": "r2", "state": "s2"}),
    ]
    assert c.answered == 2 and not c.has_pending
    c.plant_finished([3, 2])
    assert c.expected == 2 and c.done


def test_step_collector_with_skip_stale_answers_only_the_newest():
    c = StepCollector(skip_stale=True)
    c.require("state")
    for ns in (1, 2, 3):
        c.offer("state", ns, ns)
    assert c.take() == [(3, {"state": 3})]
    assert c.answered == 3 and c.newest_answered == 3
    assert c.offer("state", 2, "late") is False  # older than the newest answered
    c.plant_finished([])
    assert c.expected == 3 and c.done


def test_step_collector_answers_a_step_completed_twice_once():
    """A repeated input (the reference of a step sent again) does not answer the step twice."""
    for skip_stale in (False, True):
        c = StepCollector(skip_stale=skip_stale)
        c.require("clock")
        c.offer("clock", 5, None)
        c.offer("clock", 5, None)
        c.offer("clock", 4, None)
        expected = [5] if skip_stale else [4, 5]
        assert [ns for ns, _ in c.take()] == expected
        assert c.answered == 2

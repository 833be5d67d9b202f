"""``call_resending``: a dropped request or response is sent again, on a clock of its own."""

from __future__ import annotations

from typing import Any

from motor_sim.ros.service_calls import call_resending


class Clock:
    """Time that moves only when a wait lets it."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class Request:
    """A future answered at ``answer_at`` (None: the server dropped it)."""

    def __init__(self, clock: Clock, answer_at: float | None, value: Any) -> None:
        self.clock, self.answer_at, self.value = clock, answer_at, value
        self.cancelled = False

    def done(self) -> bool:
        answered = self.answer_at is not None and self.clock.now >= self.answer_at
        return answered or self.cancelled

    def result(self) -> Any:
        return self.value if self.done() and not self.cancelled else None

    def cancel(self) -> None:
        self.cancelled = not self.done()


def server(clock: Clock, delays: list[float | None]):
    """``send`` and ``wait`` of a server that answers the n-th request after ``delays[n]``."""
    sent: list[tuple[float, Request]] = []

    def send() -> Request:
        delay = delays[len(sent)]
        answer_at = None if delay is None else clock.now + delay
        request = Request(clock, answer_at, f"answer {len(sent)}")
        sent.append((clock.now, request))
        return request

    def wait(futures: list[Any], until: float) -> None:
        due = [f.answer_at for f in futures if f.answer_at is not None and f.answer_at <= until]
        clock.now = max(clock.now, min(due)) if due else until

    return send, wait, sent


def test_a_dropped_first_request_is_sent_again_and_its_answer_taken():
    clock = Clock()
    send, wait, sent = server(clock, [None, 0.2])
    assert call_resending(send, wait, timeout=10.0, clock=clock) == "answer 1"
    assert [t for t, _ in sent] == [0.0, 1.0]
    assert sent[0][1].cancelled  # freed in the rclpy client
    assert clock.now == 1.2


def test_an_answer_within_the_period_sends_once():
    clock = Clock()
    send, wait, sent = server(clock, [0.5])
    assert call_resending(send, wait, timeout=10.0, clock=clock) == "answer 0"
    assert len(sent) == 1 and clock.now == 0.5


def test_a_late_answer_to_an_earlier_request_counts():
    clock = Clock()
    send, wait, sent = server(clock, [1.5, None])
    assert call_resending(send, wait, timeout=10.0, clock=clock) == "answer 0"
    assert [t for t, _ in sent] == [0.0, 1.0] and sent[1][1].cancelled


def test_no_answer_gives_none_at_the_deadline_with_growing_waits():
    clock = Clock()
    send, wait, sent = server(clock, [None] * 10)
    assert call_resending(send, wait, timeout=10.0, clock=clock) is None
    assert [t for t, _ in sent] == [0.0, 1.0, 3.0, 6.0]
    assert clock.now == 10.0
    assert all(r.cancelled for _, r in sent)

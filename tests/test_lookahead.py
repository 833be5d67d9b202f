"""The reference generator's look-ahead: every step answered once, before its tick, none past
the run's end (controllers.lookahead)."""

from __future__ import annotations

import pytest

from controllers.lookahead import stamps_ahead

PERIOD = 1_000_000  # ns


def _run(steps: int, lookahead: int, duration_ns: int) -> tuple[list[int], dict[int, int]]:
    """Feed the ticks 0..steps as the node does; the published stamps and, per stamp, the tick
    after which it was published."""
    published: list[int] = []
    when: dict[int, int] = {}
    previous = ahead = None
    for k in range(steps + 1):
        stamp = k * PERIOD
        if stamp not in when:  # not published ahead: answered at its own tick
            published.append(stamp)
            when[stamp] = stamp
        for s in stamps_ahead(stamp, previous, ahead, lookahead, duration_ns):
            published.append(s)
            when[s] = stamp
            ahead = s
        previous = stamp
    return published, when


@pytest.mark.parametrize("lookahead", [1, 2, 50, 10_000])
def test_every_step_once_in_order_and_none_past_the_end(lookahead: int) -> None:
    steps = 300
    published, when = _run(steps, lookahead, steps * PERIOD)
    assert published == [k * PERIOD for k in range(steps + 1)]
    # from the second tick on, step k went out at tick max(1, k - lookahead)
    for k in range(2, steps + 1):
        assert when[k * PERIOD] == max(1, k - lookahead) * PERIOD


def test_without_a_known_end_one_step_past_the_last_tick() -> None:
    published, _ = _run(10, 1, 0)
    assert published == [k * PERIOD for k in range(12)]


def test_nothing_ahead_before_the_period_is_known() -> None:
    assert stamps_ahead(0, None, None, 50, 0) == []
    assert stamps_ahead(5, 5, None, 50, 0) == []  # a repeated tick shows no period


def test_the_end_is_the_step_nearest_the_duration() -> None:
    """A duration that is not a whole number of periods in ns still ends at its last step."""
    assert stamps_ahead(PERIOD, 0, None, 50, 3 * PERIOD - 1) == [2 * PERIOD, 3 * PERIOD]

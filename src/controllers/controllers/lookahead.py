"""Which steps the reference generator answers ahead of a /clock tick, free of ROS.

Plant stamps are k times a fixed period, so once two ticks have shown the period, the steps
after the newest tick are known; the generator publishes their references before the plant
reaches them, so the controller never waits for one (docs/controllers.md).
"""

from __future__ import annotations


def stamps_ahead(
    stamp_ns: int, previous_ns: int | None, ahead_ns: int | None, steps: int, duration_ns: int
) -> list[int]:
    """Stamps to publish after the tick ``stamp_ns``: those up to ``steps`` periods ahead of it
    that are after ``ahead_ns`` (the last one published ahead), none past ``duration_ns`` (0:
    no end known) and none before two ticks gave the period."""
    if previous_ns is None or stamp_ns <= previous_ns:
        return []
    period = stamp_ns - previous_ns
    first = max(stamp_ns, ahead_ns if ahead_ns is not None else stamp_ns) + period
    last = stamp_ns + steps * period
    if duration_ns:
        # the run's last step is the one nearest duration_ns (stamps are rounded to ns)
        last = min(last, duration_ns + period // 2)
    return list(range(first, last + 1, period))

"""Two readings of one bag compared Series by Series, and a bag read without the bulk path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from servo_sim.recording import bag_reader, bulk_decode


def read_message_by_message(bag: Path) -> bag_reader.RunData:
    """``read_bag`` as before the bulk path: rosbags' reader, every message decoded by rosbags."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bulk_decode, "layout_of", lambda msgtype, msg: None)
        patch.setattr(bag_reader, "_closed_mcap", lambda file: None)
        return bag_reader.read_bag(bag)


def bulk_topics(bag: Path) -> set[str]:
    """The topics ``read_bag`` decodes in bulk."""
    topics: set[str] = set()
    original = bag_reader._bulk_series

    def series(topic, msgtype, raw, typestore):
        out = original(topic, msgtype, raw, typestore)
        if out is not None:
            topics.add(topic)
        return out

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bag_reader, "_bulk_series", series)
        bag_reader.read_bag(bag)
    return topics


def assert_same_run_data(a: bag_reader.RunData, b: bag_reader.RunData) -> None:
    """Equal series (bit for bit, NaN where NaN), reports and topic types."""
    assert a.series.keys() == b.series.keys()
    assert a.reports == b.reports and a.topic_types == b.topic_types
    for topic, sa in a.series.items():
        sb = b.series[topic]
        assert (sa.msgtype, sa.frame_ids) == (sb.msgtype, sb.frame_ids), topic
        for name in ("stamp_ns", "log_time_ns"):
            x, y = getattr(sa, name), getattr(sb, name)
            assert x.dtype == y.dtype == np.int64 and np.array_equal(x, y), (topic, name)
        assert sa.fields.keys() == sb.fields.keys(), topic
        for name, x in sa.fields.items():
            y = sb.fields[name]
            assert x.dtype == y.dtype == np.float64, (topic, name)
            assert x.tobytes() == y.tobytes(), (topic, name)

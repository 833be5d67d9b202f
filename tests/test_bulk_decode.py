"""Bags read in bulk (numpy columns) equal bags read message by message with rosbags."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from run_data import assert_same_run_data, bulk_topics, read_message_by_message
from test_bag_bulk import EXPERIMENT

from servo_sim.experiment import load_experiment
from servo_sim.recording import bag_writer as bw
from servo_sim.recording import bulk_decode, cdr_bulk
from servo_sim.recording.bag_reader import read_bag
from servo_sim.results.rundir import plant_outputs
from servo_sim.sim.in_process import write_trace
from servo_sim.sim.loop import simulate


def test_an_in_process_bag_reads_the_same_in_bulk(tmp_path: Path) -> None:
    """Every kind of event, two controllers, a load torque: one topic (the voltage, whose frame
    id names the active controller) changes layout and is read message by message."""
    path = tmp_path / "bulk.yaml"
    path.write_text(EXPERIMENT)
    exp = load_experiment(path)
    bag = tmp_path / "run" / "bag"
    write_trace(exp, simulate(exp), bag, plant_outputs(exp))
    bulk = read_bag(bag)
    assert_same_run_data(bulk, read_message_by_message(bag))
    taken = bulk_topics(bag)
    assert "/motor/voltage" not in taken  # three frame ids
    assert {"/clock", "/joint_states", "/reference", "/smc_controller/signals"} <= taken
    assert len(bulk["/joint_states"]) == 3001


def test_columns_refuse_payloads_that_differ_outside_their_numbers() -> None:
    msgs = [bw.scalar(k * 1_000_000, float(k), "a") for k in range(3)]
    payloads = [bw.serialize(m, bulk_decode.VECTOR3_STAMPED) for m in msgs]
    layout = bulk_decode.layout_of(bulk_decode.VECTOR3_STAMPED, msgs[0])
    cols = bulk_decode.columns(layout, payloads)
    assert cols["x"].tolist() == [0.0, 1.0, 2.0]
    assert bulk_decode.stamp_ns(cols).tolist() == [0, 1_000_000, 2_000_000]
    other = bw.serialize(bw.scalar(0, 5.0, "b"), bulk_decode.VECTOR3_STAMPED)  # same size
    assert len(other) == len(payloads[0])
    assert bulk_decode.columns(layout, [*payloads, other]) is None
    longer = bw.serialize(bw.scalar(0, 5.0, "bb"), bulk_decode.VECTOR3_STAMPED)
    assert bulk_decode.columns(layout, [*payloads, longer]) is None


def test_columns_read_back_what_the_bulk_writer_wrote() -> None:
    """cdr_bulk's writing layout and the reading layout of its first message agree."""
    names = ["u", "sigma"]
    rng = np.random.default_rng(3)
    values = {"position.0": rng.normal(size=50), "position.1": rng.normal(size=50)}
    ns = np.arange(50, dtype=np.int64) * 1_000_003
    rows = cdr_bulk.joint_state(names, empty=("velocity", "effort")).fill(
        50, {**cdr_bulk.stamps(ns), **values}
    )
    payloads = [r.tobytes() for r in rows]
    first = bw.named_values(int(ns[0]), names, [values["position.0"][0], values["position.1"][0]])
    cols = bulk_decode.columns(bulk_decode.layout_of(bulk_decode.JOINT_STATE, first), payloads)
    assert np.array_equal(cols["position.1"], values["position.1"])
    assert np.array_equal(bulk_decode.stamp_ns(cols), ns)

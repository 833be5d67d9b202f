"""Section 5: the recorder node against the bare rosbags writer, N Vector3Stamped, none lost."""

from __future__ import annotations

import json
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from bench.common import ROOT, Row, Section, python, timed
from bench.ros_common import executor_env, helper, result_line
from motor_sim import topics
from motor_sim.ros_params import write_node_parameters
from servo_sim.orchestration.domains import reserve_domain
from servo_sim.recording.bag_reader import read_bag

TOPIC = topics.TACH_VOLTAGE
MSGTYPE = "geometry_msgs/msg/Vector3Stamped"


def bare_writer(n: int, bag: Path) -> float:
    """Seconds to serialize-free write ``n`` pre-serialized messages with rosbags (mcap)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    cls = store.types[MSGTYPE]
    hdr = store.types["std_msgs/msg/Header"]
    tm = store.types["builtin_interfaces/msg/Time"]
    vec = store.types["geometry_msgs/msg/Vector3"]
    data = [
        store.serialize_cdr(
            cls(header=hdr(stamp=tm(sec=0, nanosec=(k + 1) * 1_000_000 % 10**9), frame_id=""),
                vector=vec(x=float(k), y=0.0, z=0.0)),
            MSGTYPE,
        )
        for k in range(n)
    ]  # fmt: skip

    def write() -> None:
        with Writer(bag, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP) as w:
            conn = w.add_connection(TOPIC, MSGTYPE, typestore=store)
            for k, raw in enumerate(data):
                w.write(conn, (k + 1) * 1_000_000, raw)

    seconds, _ = timed(write)
    return seconds


def recorder_run(n: int, tmp: Path) -> dict[str, Any]:
    bag = tmp / "bag"
    params = tmp / "recorder.yaml"
    write_node_parameters(
        params, "recorder", {"output": str(bag), "topics": [TOPIC], "wait_for": ["bench_publisher"]}
    )
    with executor_env("events"), reserve_domain() as domain:
        env = domain.environment()
        rec = subprocess.Popen(
            [python(), "-m", "servo_sim.recording.recorder_node", "--ros-args", "--params-file",
             str(params)],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            pub = result_line(helper("publish", env, "--n", str(n), "--topic", TOPIC), 300.0)
            out, err = rec.communicate(timeout=120.0)
            t_end = time.monotonic()
        finally:
            if rec.poll() is None:
                rec.kill()
    summary = json.loads([ln for ln in out.splitlines() if ln.startswith("{")][-1])
    table = read_bag(bag)
    recorded = summary["counts"].get(TOPIC, 0)
    return {
        "n": n,
        "publish_seconds": pub["t_last"] - pub["t_first"],
        "until_acked_seconds": pub["t_acked"] - pub["t_first"],
        "until_bag_closed_seconds": t_end - pub["t_first"],
        "recorder_complete": summary["complete"],
        "recorded": recorded,
        "lost": n - recorded,
        "read_back": _count(table),
        "stderr_tail": err[-300:] if summary["complete"] is not True else "",
    }


def _count(data: Any) -> int:
    """Messages of TOPIC read back from the bag (all distinct stamps)."""
    series = data.series.get(TOPIC)
    return 0 if series is None else len(set(series.stamp_ns.tolist()))


def run(quick: bool) -> Section:
    sec = Section("recorder", "5. Recorder: messages/s written, none lost, vs bare rosbags writer")
    n = 2000 if quick else 20000
    with tempfile.TemporaryDirectory(prefix="servo_rec_") as tmp:
        rec = recorder_run(n, Path(tmp))
        t_bare = bare_writer(n, Path(tmp) / "bare")
    rate = n / rec["until_acked_seconds"]
    closed = n / rec["until_bag_closed_seconds"]
    bare = n / t_bare
    rec["bare_seconds"] = t_bare
    sec.raw = rec
    sec.rows.append(
        Row(f"{n} Vector3Stamped, publisher process -> recorder_node (mcap)",
            f"{rate:.0f} msg/s acked ({closed:.0f} incl. finish + bag close)",
            f"{bare:.0f} msg/s (rosbags Writer, same bytes, in-process)",
            f"{rate / bare:.2f}", f"lost {rec['lost']}, read back {rec['read_back']} distinct, "
            f"complete {rec['recorder_complete']}")
    )  # fmt: skip
    sec.notes.append(
        "Recorder rate: N over the time from the publisher's first publish until every sample is "
        "acknowledged by the recorder's reliable reader (wait_for_all_acked); in brackets until "
        "the recorder process exited with the bag closed (includes its 50 ms finish check, the "
        "report round trip and rclpy shutdown), CLOCK_MONOTONIC across processes. The publisher "
        "uses motor_sim.ros.backpressure.publish (reliable keep-all), so the rate is what the "
        "recorder "
        "sustains with nothing dropped. The bare writer writes the same N pre-serialized CDR "
        "messages straight to an MCAP bag: no DDS, no callbacks, no process boundary."
    )
    _in_process_bag(sec, quick)
    return sec


def _in_process_bag(sec: Section, quick: bool) -> None:
    """An in-process run's bag: bulk CDR and one-pass MCAP (``write_trace``) against rosbags'
    writer message by message (``write_trace_messages``) on the same trace, interleaved, and
    the two bags' messages compared byte for byte."""
    from rosbags.highlevel import AnyReader

    from bench.common import EXPERIMENTS, interleaved
    from servo_sim.experiment import load_experiment
    from servo_sim.results import rundir
    from servo_sim.sim.batch import variant
    from servo_sim.sim.in_process import write_trace, write_trace_messages
    from servo_sim.sim.loop import simulate

    exp = load_experiment(EXPERIMENTS / "arsmc_motor_1khz.yaml")
    if quick:
        exp = variant(exp, plant={"duration": 1.0})
    trace = simulate(exp)
    outputs = rundir.plant_outputs(exp)
    with tempfile.TemporaryDirectory(prefix="servo_inbag_") as tmp:
        bags = {"bulk": Path(tmp) / "bulk", "rosbags": Path(tmp) / "rosbags"}
        counter = iter(range(1000))

        def writer(name: str, fn):
            def run() -> None:
                bags[name] = bags[name].with_name(f"{name}{next(counter)}")
                fn(exp, trace, bags[name], outputs)

            return run

        fns = {
            "bulk": writer("bulk", write_trace),
            "rosbags": writer("rosbags", write_trace_messages),
        }
        res = interleaved(fns, 1 if quick else 3)

        def messages(bag: Path) -> list:
            with AnyReader([bag]) as reader:
                return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]

        bulk, reference = messages(bags["bulk"]), messages(bags["rosbags"])
    n = len(reference)
    same = bulk == reference
    rate, ref_rate = n / res["bulk"]["median"], n / res["rosbags"]["median"]
    sec.raw["in_process_bag"] = {
        "messages": n,
        "bulk_s": res["bulk"]["times"],
        "rosbags_s": res["rosbags"]["times"],
        "byte_equal": same,
    }
    sec.rows.append(
        Row(f"in-process bag of arsmc_motor_1khz ({n} messages): bulk CDR + one-pass MCAP",
            f"{rate:.0f} msg/s (median of {len(res['bulk']['times'])})",
            f"{ref_rate:.0f} msg/s (rosbags Writer, message by message, same trace)",
            f"{rate / ref_rate:.1f}x; target >= 200k msg/s: {'met' if rate >= 2e5 else 'missed'}",
            f"messages byte-equal: {same}")
    )  # fmt: skip

"""Read a recorded run back into numpy arrays (pure Python: rosbags, no ROS graph).

:func:`read_bag` accepts a rosbag2 directory or its single ``.mcap`` / ``.db3`` file. A bag whose
recorder was killed (no ``metadata.yaml``, MCAP without summary and footer) is still read: the MCAP
records are scanned up to the first incomplete one and ``RunData.truncated`` is set. Every problem
is a :class:`BagError` with a one-line message naming the file.
"""

from __future__ import annotations

import binascii
import functools
import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from motor_sim.reports import REPORT_TOPIC, REPORT_TYPE, ReportError, parse_report
from motor_sim.topics import CLOCK, JOINT_STATES, OUTPUT_JOINT
from servo_sim.errors import ServoSimError
from servo_sim.recording import bulk_decode
from servo_sim.recording.bulk_decode import (  # the message types, named once
    CLOCK_TYPE,
    JOINT_STATE,
    JOINT_TRAJECTORY,
    VECTOR3_STAMPED,
    WRENCH_STAMPED,
)

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

# rosbags' readers and type store and the decompressors are imported where a bag is read:
# the in-process run and `servo-sim --help` use this module's types only.


@functools.lru_cache(maxsize=1)
def jazzy_typestore() -> Typestore:
    """rosbags' ROS 2 Jazzy type store (built on first use)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def __getattr__(name: str) -> Any:
    if name == "TYPESTORE":  # the module constant of earlier versions, now built on first use
        return jazzy_typestore()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")



# Message type -> names of the per-message values a Series of that type holds (besides stamp).
SERIES_FIELDS: Mapping[str, tuple[str, ...]] = {
    VECTOR3_STAMPED: ("value",),
    JOINT_STATE: ("position", "velocity", "effort"),
    WRENCH_STAMPED: ("torque_z",),
    CLOCK_TYPE: (),
    JOINT_TRAJECTORY: ("positions", "velocities", "accelerations"),
}
SUPPORTED_TYPES = frozenset(SERIES_FIELDS) | {REPORT_TYPE}
#: A JointState topic ending in this is a controller's signal bundle (``/<node>/signals``).
SIGNALS_SUFFIX = "/signals"

_MCAP_MAGIC = b"\x89MCAP0\r\n"


class BagError(ServoSimError, ValueError):
    """A path that is no readable bag, or a bag without the expected topics."""


@dataclass(frozen=True)
class Series:
    """Samples of one topic in receive (log) order.

    Attributes
    ----------
    topic, msgtype
        Topic name and ROS 2 message type.
    stamp_ns
        int64 header stamp (for Clock: the clock time) in nanoseconds of simulation time.
    log_time_ns
        int64 bag log time in nanoseconds (the recorder writes simulation time here too).
    fields
        Name -> float64 array, one value per message; see ``SERIES_FIELDS``: ``value``
        (Vector3Stamped ``vector.x``), ``position``/``velocity``/``effort`` (JointState, joint
        ``output_shaft``, NaN where the joint or the array is missing), ``torque_z``
        (WrenchStamped ``wrench.torque.z``). A controller's ``/<node>/signals`` also appears
        split into one Series ``/<node>/<signal>`` per name, with its values in ``value``.
    """

    topic: str
    msgtype: str
    stamp_ns: np.ndarray
    log_time_ns: np.ndarray
    fields: Mapping[str, np.ndarray]
    frame_ids: tuple[str, ...] = ()

    @property
    def stamp(self) -> np.ndarray:
        """Header stamp in seconds (float64) of simulation time."""
        return self.stamp_ns / 1e9

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "stamp":
            return self.stamp
        return self.fields[name]

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass(frozen=True)
class RunData:
    """Everything :func:`read_bag` extracted from one bag.

    Attributes
    ----------
    path
        The bag as given.
    series
        Topic -> Series for every topic of a type in ``SERIES_FIELDS`` (also topics without
        messages, as empty arrays).
    reports
        Node name -> {topic: count} from the publication reports in the bag (last one per node).
    topic_types
        Topic -> message type of every connection in the bag, supported or not.
    truncated
        True when the bag was not closed (recorder killed) or its file is cut: only the complete
        records up to the damage were read.
    """

    path: Path
    series: dict[str, Series]
    reports: dict[str, dict[str, int]] = field(default_factory=dict)
    topic_types: dict[str, str] = field(default_factory=dict)
    truncated: bool = False

    def __getitem__(self, topic: str) -> Series:
        return self.series[topic]

    def __contains__(self, topic: object) -> bool:
        return topic in self.series

    def has_data(self, topic: str) -> bool:
        """Whether the bag holds at least one message on ``topic``."""
        return topic in self.series and len(self.series[topic]) > 0

    @property
    def joint_states(self) -> Series | None:
        return self.series.get(JOINT_STATES)

    @property
    def clock(self) -> Series | None:
        return self.series.get(CLOCK)


def read_bag(path: str | Path, typestore: Typestore | None = None) -> RunData:
    """Read a rosbag2 bag (directory, ``.mcap`` or ``.db3``) into a :class:`RunData`.

    Raises
    ------
    BagError
        The path does not exist, is no bag, is corrupt beyond recovery, or holds none of the
        supported message types.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: does not exist")
    if typestore is None:
        typestore = jazzy_typestore()
    storage_file = _storage_file(path)
    truncated = False
    closed = _closed_mcap(storage_file)
    if closed is not None:
        connections, messages = closed
        truncated = path.is_dir() and not (path / "metadata.yaml").exists()
    else:
        try:
            connections, messages = _read_with_rosbags(path, storage_file, typestore)
        except Exception as err:  # rosbags raises several unrelated types for damaged files
            if storage_file.suffix != ".mcap":
                raise BagError(f"{storage_file}: not a readable bag ({_one_line(err)})") from err
            connections, messages, _ = _scan_mcap(storage_file)
            truncated = True
        else:
            truncated = path.is_dir() and not (path / "metadata.yaml").exists()

    topic_types = {topic: msgtype for topic, msgtype in connections}
    wanted = {t: m for t, m in topic_types.items() if m in SUPPORTED_TYPES}
    if not wanted:
        found = ", ".join(f"{t} [{m}]" for t, m in sorted(topic_types.items())) or "nothing"
        raise BagError(
            f"{storage_file}: none of the expected topics (types {sorted(SUPPORTED_TYPES)}); "
            f"found {found}"
        )
    try:
        return _collect(path, wanted, topic_types, messages, truncated, typestore)
    except Exception as err:  # rosbags' SerdeError and friends on a corrupt message
        raise BagError(f"{storage_file}: undecodable message ({_one_line(err)})") from err


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def _storage_file(path: Path) -> Path:
    """The one storage file of a bag (for messages naming the file)."""
    if path.is_file():
        if path.suffix not in (".mcap", ".db3"):
            raise BagError(f"{path}: not a rosbag2 bag (expected a directory, .mcap or .db3)")
        return path
    files = sorted([*path.glob("*.mcap"), *path.glob("*.db3")])
    if not files:
        raise BagError(f"{path}: not a rosbag2 bag (no .mcap or .db3 file in the directory)")
    if len(files) > 1:
        raise BagError(f"{path}: split bags are not supported ({[f.name for f in files]})")
    return files[0]


_Messages = list[tuple[str, int, bytes]]  # (topic, log time ns, CDR bytes)


def _read_with_rosbags(
    path: Path, storage_file: Path, typestore: Typestore
) -> tuple[list[tuple[str, str]], _Messages]:
    # A directory without metadata.yaml (recorder killed) is read through its storage file.
    source = path if path.is_dir() and (path / "metadata.yaml").exists() else storage_file
    from rosbags.highlevel import AnyReader

    with AnyReader([source], default_typestore=typestore) as reader:
        connections = [(c.topic, c.msgtype) for c in reader.connections]
        wanted = [c for c in reader.connections if c.msgtype in SUPPORTED_TYPES]
        messages = [(c.topic, t, bytes(d)) for c, t, d in reader.messages(connections=wanted)]
    return connections, messages


def _closed_mcap(file: Path) -> tuple[list[tuple[str, str]], _Messages] | None:
    """An MCAP file read to its footer in one pass, when it has one and each topic's log times
    never decrease (then file order is rosbags' time order, 3x sooner); else None."""
    if file.suffix != ".mcap":
        return None
    try:
        connections, messages, footer = _scan_mcap(file)
    except BagError:
        return None
    last: dict[str, int] = {}
    for topic, log_time, _ in messages:
        if log_time < last.get(topic, log_time):
            return None
        last[topic] = log_time
    return (connections, messages) if footer else None


def _scan_mcap(file: Path) -> tuple[list[tuple[str, str]], _Messages, bool]:
    """Read the complete records of an MCAP file, also one that has no usable summary or
    footer; whether its footer was reached comes third."""
    data = file.read_bytes()
    if data[:8] != _MCAP_MAGIC:
        raise BagError(f"{file}: not an MCAP file (bad magic)")
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    messages: _Messages = []
    footer = False
    try:
        for opcode, body in _records(data, 8):
            if opcode == 0x06:  # chunk: its records are schemas, channels and messages
                for inner_op, inner in _records(_chunk_payload(body), 0, strict=True):
                    _take(inner_op, inner, schemas, channels, messages)
            elif opcode in (0x0F, 0x02):  # data end (the summary follows), footer
                footer = _has_footer(data)
                break
            else:
                _take(opcode, body, schemas, channels, messages)
    except (struct.error, ValueError, RuntimeError) as err:
        raise BagError(f"{file}: corrupt MCAP ({_one_line(err)})") from err
    if not messages:
        raise BagError(f"{file}: truncated or corrupt: no complete message could be recovered")
    return list(channels.values()), messages, footer


def _has_footer(data: bytes) -> bool:
    """A footer record (opcode 0x02, a 20-byte body) then the magic end the file."""
    tail = data[-37:]
    return (
        len(data) >= 8 + 37
        and tail[0] == 0x02
        and tail[1:9] == (20).to_bytes(8, "little")
        and tail[29:] == _MCAP_MAGIC
    )


def _records(data: bytes, pos: int, *, strict: bool = False) -> Iterator[tuple[int, bytes]]:
    """(opcode, body) of each complete record from ``pos``; stops at the first incomplete one."""
    end = len(data)
    while pos + 9 <= end:
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if pos + 9 + length > end:
            break
        yield opcode, data[pos + 9 : pos + 9 + length]
        pos += 9 + length
    if strict and pos != end:
        raise ValueError(f"incomplete record at offset {pos} of a chunk")


def _chunk_payload(body: bytes) -> bytes:
    _, _, size, crc = struct.unpack_from("<QQQI", body, 0)
    (clen,) = struct.unpack_from("<I", body, 28)
    compression = body[32 : 32 + clen].decode()
    (csize,) = struct.unpack_from("<Q", body, 32 + clen)
    payload = body[40 + clen : 40 + clen + csize]
    if compression == "zstd":
        try:
            from compression import zstd  # Python >= 3.14
        except ImportError:  # pragma: no cover - depends on the interpreter
            from backports import zstd
        payload = zstd.decompress(payload)
    elif compression == "lz4":
        from lz4.frame import decompress as lz4_decompress

        payload = lz4_decompress(payload)
    elif compression:
        raise ValueError(f"unsupported chunk compression {compression!r}")
    if len(payload) != size:
        raise ValueError(f"chunk size {len(payload)} != {size}")
    if crc and binascii.crc32(payload) != crc:
        raise ValueError("chunk CRC mismatch")
    return payload


def _string(body: bytes, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", body, pos)
    return body[pos + 4 : pos + 4 + n].decode(), pos + 4 + n


def _take(
    opcode: int,
    body: bytes,
    schemas: dict[int, str],
    channels: dict[int, tuple[str, str]],
    messages: _Messages,
) -> None:
    if opcode == 0x03:  # schema: id, name, encoding, data
        (sid,) = struct.unpack_from("<H", body, 0)
        schemas[sid], _ = _string(body, 2)
    elif opcode == 0x04:  # channel: id, schema id, topic, encoding, metadata
        cid, sid = struct.unpack_from("<HH", body, 0)
        topic, _ = _string(body, 4)
        channels[cid] = (topic, schemas.get(sid, ""))
    elif opcode == 0x05:  # message: channel id, sequence, log time, publish time, data
        cid, _, log_time, _ = struct.unpack_from("<HIQQ", body, 0)
        if cid in channels:
            messages.append((channels[cid][0], log_time, bytes(body[22:])))


def _collect(
    path: Path,
    wanted: dict[str, str],
    topic_types: dict[str, str],
    messages: _Messages,
    truncated: bool,
    typestore: Typestore,
) -> RunData:
    raw: dict[str, list[tuple[int, bytes]]] = {t: [] for t in wanted}
    for topic, log_time, data in messages:
        if topic in raw:
            raw[topic].append((log_time, data))

    series: dict[str, Series] = {}
    reports: dict[str, dict[str, int]] = {}
    for topic, msgtype in wanted.items():
        if msgtype == REPORT_TYPE:
            if topic != REPORT_TOPIC:
                continue  # a DiagnosticStatus elsewhere is no publication report
            for _, data in raw[topic]:
                try:
                    name, counts = parse_report(typestore.deserialize_cdr(data, msgtype))
                except ReportError:
                    continue
                reports[name] = counts
            continue
        bulk = _bulk_series(topic, msgtype, raw[topic], typestore)
        if bulk is not None:
            series.update(bulk)
            continue
        items = [(t, typestore.deserialize_cdr(data, msgtype)) for t, data in raw[topic]]
        series[topic] = _series(topic, msgtype, items)
        if msgtype == JOINT_STATE and topic.endswith(SIGNALS_SUFFIX):
            series.update(_signal_series(topic, items))
    return RunData(
        path=path, series=series, reports=reports, topic_types=topic_types, truncated=truncated
    )


def _bulk_series(
    topic: str, msgtype: str, raw: list[tuple[int, bytes]], typestore: Typestore
) -> dict[str, Series] | None:
    """The Series of ``topic`` (and its signals) from :mod:`bulk_decode`, equal to what
    :func:`_series` gives; None when its messages do not share one layout."""
    if not raw:
        return None
    first = typestore.deserialize_cdr(raw[0][1], msgtype)
    layout = bulk_decode.layout_of(msgtype, first)
    cols = None if layout is None else bulk_decode.columns(layout, [d for _, d in raw])
    if cols is None:
        return None
    n = len(raw)
    log_time = np.array([t for t, _ in raw], dtype=np.int64)
    stamps = bulk_decode.stamp_ns(cols)
    fields: dict[str, np.ndarray] = {}
    if msgtype == VECTOR3_STAMPED:
        fields["value"] = cols["x"]
    elif msgtype == WRENCH_STAMPED:
        fields["torque_z"] = cols["torque.z"]
    elif msgtype == JOINT_STATE:
        names = list(first.name)
        index = names.index(OUTPUT_JOINT) if OUTPUT_JOINT in names else None
        for name in SERIES_FIELDS[JOINT_STATE]:
            fields[name] = cols.get(f"{name}.{index}", np.full(n, np.nan))
    elif msgtype == JOINT_TRAJECTORY:
        for name in SERIES_FIELDS[JOINT_TRAJECTORY]:
            fields[name] = cols.get(f"points.0.{name}.0", np.full(n, np.nan))
    frame_ids = () if msgtype == CLOCK_TYPE else (first.header.frame_id,) * n
    out = {topic: Series(topic, msgtype, stamps, log_time, fields, frame_ids)}
    if msgtype == JOINT_STATE and topic.endswith(SIGNALS_SUFFIX):
        if len(set(first.name)) != len(first.name):
            return None  # a name twice: _signal_series joins its samples
        base = topic[: -len(SIGNALS_SUFFIX)]
        for i, name in enumerate(first.name[: len(first.position)]):
            out[f"{base}/{name}"] = Series(
                f"{base}/{name}", JOINT_STATE, stamps, log_time, {"value": cols[f"position.{i}"]}
            )
    return out


def _series(topic: str, msgtype: str, items: list[tuple[int, Any]]) -> Series:
    log_time = np.array([t for t, _ in items], dtype=np.int64)
    msgs = [m for _, m in items]
    stamps = [m.clock if msgtype == CLOCK_TYPE else m.header.stamp for m in msgs]
    stamp_ns = np.array([s.sec * 1_000_000_000 + s.nanosec for s in stamps], dtype=np.int64)
    fields: dict[str, np.ndarray] = {}
    if msgtype == VECTOR3_STAMPED:
        fields["value"] = np.array([m.vector.x for m in msgs], dtype=np.float64)
    elif msgtype == WRENCH_STAMPED:
        fields["torque_z"] = np.array([m.wrench.torque.z for m in msgs], dtype=np.float64)
    elif msgtype == JOINT_STATE:
        for name in SERIES_FIELDS[JOINT_STATE]:
            fields[name] = np.array([_joint_value(m, name) for m in msgs], dtype=np.float64)
    elif msgtype == JOINT_TRAJECTORY:
        for name in SERIES_FIELDS[JOINT_TRAJECTORY]:
            fields[name] = np.array([_first_point(m, name) for m in msgs], dtype=np.float64)
    frame_ids = () if msgtype == CLOCK_TYPE else tuple(m.header.frame_id for m in msgs)
    return Series(topic, msgtype, stamp_ns, log_time, fields, frame_ids)


def _signal_series(topic: str, items: list[tuple[int, Any]]) -> dict[str, Series]:
    """``/<node>/signals`` split into one Series per named signal, ``/<node>/<name>``, with
    the value in ``value`` (as if each had been a Vector3Stamped topic of its own)."""
    base = topic[: -len(SIGNALS_SUFFIX)]
    per_name: dict[str, list[tuple[int, int, float]]] = {}
    for log_time, msg in items:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        for name, value in zip(msg.name, msg.position, strict=False):
            per_name.setdefault(name, []).append((stamp, log_time, float(value)))
    out = {}
    for name, rows in per_name.items():
        stamps, log_times, values = zip(*rows, strict=True)
        out[f"{base}/{name}"] = Series(
            f"{base}/{name}",
            JOINT_STATE,
            np.array(stamps, dtype=np.int64),
            np.array(log_times, dtype=np.int64),
            {"value": np.array(values, dtype=np.float64)},
        )
    return out


def _first_point(msg: Any, name: str) -> float:
    """``name`` (positions, velocities, accelerations) of the first point's first joint."""
    try:
        return float(getattr(msg.points[0], name)[0])
    except IndexError:
        return float("nan")


def _joint_value(msg: Any, name: str) -> float:
    try:
        index = list(msg.name).index(OUTPUT_JOINT)
        return float(getattr(msg, name)[index])
    except (ValueError, IndexError):
        return float("nan")

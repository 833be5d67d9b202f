"""Write many serialized messages into a rosbags MCAP bag at once (numpy, not one call each).

rosbags' writer builds each MCAP message record and its index entry in Python, about 8 µs a
message. :class:`RecordStream` collects messages as arrays (a topic's payloads of every step),
orders them by ``(step, slot, sequence)``, lays out the message records in one buffer and writes
the chunks and message indexes exactly as ``rosbags.rosbag2.storage_mcap.McapWriter`` does
(1 MiB chunks, no compression), so the bag is byte-for-byte the one rosbags would write
(``tests/test_bag_bulk.py`` compares the files). It relies on that writer's internals, pinned by
``requirements.txt``.
"""

from __future__ import annotations

from collections import defaultdict
from io import BytesIO

import numpy as np
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk

_CHUNK_LIMIT = 2**20  # rosbags closes a chunk after the message that takes it past this
_RECORD_HEADER = 31  # op (1) + length (8) + channel (2) + sequence (4) + log and publish time


class RecordStream:
    """Messages to write, each at a ``(step, slot, sequence)`` position of the final order."""

    def __init__(self) -> None:
        self._parts: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, int, np.ndarray]] = []

    def add(
        self, channel: int, log_ns: np.ndarray, steps: np.ndarray, slot: int, payloads: np.ndarray
    ) -> None:
        """``payloads[i]`` (``(n, size)`` uint8) at ``steps[i]`` with log time ``log_ns[i]``."""
        n = len(payloads)
        if n:
            log_ns, steps = np.asarray(log_ns, np.int64), np.asarray(steps, np.int64)
            self._parts.append((channel, log_ns, steps, np.zeros(n, np.int64), slot, payloads))

    def add_bytes(self, channel: int, log_ns: int, step: int, slot: int, seq: int, data: bytes):
        """One message of any shape (events, reports)."""
        payload = np.frombuffer(data, dtype=np.uint8).reshape(1, -1)
        self._parts.append(
            (channel, np.array([log_ns]), np.array([step]), np.array([seq]), slot, payload)
        )

    def __len__(self) -> int:
        return sum(len(p[5]) for p in self._parts)

    def write_to(self, writer: Writer) -> None:
        """Append every message to the open ``writer`` (an MCAP bag without compression)."""
        storage = writer.storage
        if not isinstance(storage, McapWriter) or storage.compression:
            raise TypeError("RecordStream writes uncompressed MCAP bags only")
        if not self._parts:
            return
        stream, cid, ts, starts, ends = self._layout()
        self._write_chunks(storage, stream, cid, ts, starts, ends)
        per_channel = np.bincount(cid)  # channel ids are small ints (np.unique: numpy.ma too)
        for c in np.flatnonzero(per_channel).tolist():
            count = int(per_channel[c])
            storage.channel_stats[c] += count
            writer.counts[c] += count
        t_min, t_max = int(ts.min()), int(ts.max())
        storage.message_start_time = min(storage.message_start_time, t_min)
        storage.message_end_time = max(storage.message_end_time, t_max)
        writer.min_timestamp = min(writer.min_timestamp, t_min)
        writer.max_timestamp = max(writer.max_timestamp, t_max)
        self._parts = []

    def _layout(self):
        """One buffer of message records in order, with each record's channel, time and span."""
        cid = np.concatenate([np.full(len(p[5]), p[0]) for p in self._parts])
        ts = np.concatenate([p[1] for p in self._parts])
        step = np.concatenate([p[2] for p in self._parts])
        seq = np.concatenate([p[3] for p in self._parts])
        slot = np.concatenate([np.full(len(p[5]), p[4]) for p in self._parts])
        size = np.concatenate([np.full(len(p[5]), p[5].shape[1] + _RECORD_HEADER)
                               for p in self._parts])  # fmt: skip
        order = np.lexsort((seq, slot, step))
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        ends = np.cumsum(size[order])
        starts_sorted = ends - size[order]
        start_of = starts_sorted[rank]  # each message's start, in insertion order
        stream = np.empty(int(ends[-1]), dtype=np.uint8)
        first = 0
        for channel, log_ns, _, _, _, payloads in self._parts:
            n, width = payloads.shape
            rec = np.empty((n, width + _RECORD_HEADER), dtype=np.uint8)
            rec[:, 0] = 0x05
            rec[:, 1:9] = _u8(np.full(n, width + _RECORD_HEADER - 9, np.uint64), 8)
            rec[:, 9:11] = _u8(np.full(n, channel, np.uint16), 2)
            rec[:, 11:15] = 0
            rec[:, 15:23] = _u8(log_ns.astype(np.uint64), 8)
            rec[:, 23:31] = rec[:, 15:23]
            rec[:, 31:] = payloads
            _scatter(stream, start_of[first : first + n], rec)
            first += n
        return stream, cid[order], ts[order], starts_sorted, ends

    @staticmethod
    def _write_chunks(storage, stream, cid, ts, starts, ends) -> None:
        """Split into chunks where rosbags would and write each with its message indexes.

        The pending chunk's bytes and messages (schemas, channels, earlier writes) start the
        first chunk; what is left after the last full chunk becomes the pending chunk, as
        rosbags leaves it.
        """
        pending = storage.chunk
        prefix = pending.bio.getvalue()
        old = [(c, t, o) for c, entries in pending.msgs.items() for t, o in entries]
        old.sort(key=lambda e: e[2])
        pre = np.array(old, dtype=np.int64).reshape(-1, 3)
        pos, i0, n = -len(prefix), 0, len(ends)
        while i0 < n:
            i1 = int(np.searchsorted(ends, pos + _CHUNK_LIMIT, side="right"))
            last = min(i1, n - 1)
            body = stream[max(pos, 0) : int(ends[last])].tobytes()
            data = (prefix + body) if pos < 0 else body
            c, t, o = cid[i0 : last + 1], ts[i0 : last + 1], starts[i0 : last + 1] - pos
            if len(pre):
                c, t, o = (np.concatenate((pre[:, j], a)) for j, a in enumerate((c, t, o)))
                pre = pre[:0]
            if i1 < n:
                _close_chunk(storage, data, c, t, o)
            else:
                chunk = PendingChunk(int(t.min()), int(t.max()), BytesIO(), defaultdict(list))
                chunk.bio.write(data)
                for ci, ti, oi in zip(c.tolist(), t.tolist(), o.tolist(), strict=True):
                    chunk.msgs[ci].append((ti, oi))
                storage.chunk = chunk
                return
            prefix = b""
            pos, i0 = int(ends[last]), last + 1
        storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))


def _scatter(stream: np.ndarray, where: np.ndarray, rec: np.ndarray) -> None:
    """``stream[where[i] : where[i] + width] = rec[i]`` for every i, as strided copies.

    A topic's records usually sit at a constant distance (one step's records); each run of
    constant distance is one strided view, instead of an index array of every byte.
    """
    n, width = rec.shape
    if n == 1:
        stream[where[0] : where[0] + width] = rec[0]
        return
    d = np.diff(where)
    breaks = (np.flatnonzero(d[1:] != d[:-1]) + 1).tolist()
    for a, b in zip([0, *breaks], [*breaks, n - 1], strict=True):  # runs a..b, inclusive
        start, stride = int(where[a]), int(d[a])
        view = np.lib.stride_tricks.as_strided(
            stream[start:], shape=(b - a + 1, width), strides=(stride, 1), writeable=True
        )
        view[:] = rec[a : b + 1]


def _u8(values: np.ndarray, width: int) -> np.ndarray:
    """Little-endian bytes of each value, ``(n, width)``."""
    return values.astype(values.dtype.newbyteorder("<")).view(np.uint8).reshape(-1, width)


def _le(value: int, width: int) -> bytes:
    return int(value).to_bytes(width, "little")


def _close_chunk(storage: McapWriter, data: bytes, cid, ts, offsets) -> None:
    """What ``McapWriter.close_chunk`` writes for a chunk holding ``data`` and these messages."""
    start, end = int(ts.min()), int(ts.max())
    rec = _le(start, 8) + _le(end, 8) + _le(len(data), 8) + _le(0, 4)
    rec += _le(0, 4) + _le(len(data), 8) + data  # compression '' and the uncompressed data
    bio = storage.bio
    chunk_start = bio.tell()
    bio.write(b"\x06" + _le(len(rec), 8) + rec)
    chunk_end = bio.tell()
    _, first = np.unique(cid, return_index=True)
    index = []
    for c in cid[np.sort(first)].tolist():
        mask = cid == c
        index.append((c, bio.tell()))
        pairs = np.column_stack((ts[mask], offsets[mask])).astype("<u8").tobytes()
        body = _le(c, 2) + _le(len(pairs), 4) + pairs
        bio.write(b"\x07" + _le(len(body), 8) + body)
    info = BytesIO()
    info.write(_le(start, 8) + _le(end, 8) + _le(chunk_start, 8) + _le(chunk_end - chunk_start, 8))
    info.write(_le(len(index) * 10, 4))
    for c, offset in index:
        info.write(_le(c, 2) + _le(offset, 8))
    info.write(_le(bio.tell() - chunk_end, 8) + _le(0, 4) + _le(len(data), 8) + _le(len(data), 8))
    storage.chunks.append(info)

"""Rows of named values for the recorder: many steps of a per-step bundle in one message.

The recorder needs every step but not at once, so the plant's ``/motor/state`` and a
controller's ``/<node>/signals`` also go out as ``<topic>/batch``, ``BATCH_STEPS`` steps per
message, and the recorder writes the per-step messages from those rows (byte for byte what the
per-step packer gives). One delivery per batch instead of one per step keeps the recorder's
process from waking up on the loop's two cores every step.

A batch is a ``sensor_msgs/JointState``: ``header`` = the last row's stamp and the rows' frame
id, ``name`` = the value names, ``position`` = the rows one after the other, ``velocity``
empty, ``effort`` = each row's stamp in ns (a float64 holds integers exactly below 2**53 ns,
104 days of simulated time; later stamps are refused).
"""

from __future__ import annotations

from collections.abc import Sequence

from motor_sim.ros.wire import _STAMP, WireError, _f64_seq, _frame_id, _strings, _Template, stamp_ns

#: Steps per batch: the recorder lags the loop by at most this many steps (20 ms at 1 kHz).
BATCH_STEPS = 20
#: Stamps beyond this (ns) do not survive the float64 of ``effort``.
MAX_STAMP_NS = 2**53
_NS = 1_000_000_000


def batch_topic(topic: str) -> str:
    """``<topic>/batch``: where ``topic``'s per-step bundles go in rows."""
    return f"{topic}/batch"


class RowsPacker:
    """Packs batches of one bundle shape (names and frame id fixed)."""

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        t = _Template()
        self._stamp = t.header(frame_id)
        t.u32(len(names))
        for name in names:
            t.string(name)
        self._prefix = t.buf
        self.width = len(names)

    def pack(self, stamps: Sequence[int], rows: Sequence[Sequence[float]]) -> bytes:
        """One message carrying ``rows`` (one value per name each) stamped ``stamps``."""
        if len(stamps) != len(rows) or not stamps:
            raise WireError(f"{len(stamps)} stamps for {len(rows)} rows")
        if stamps[-1] >= MAX_STAMP_NS or min(stamps) < 0:
            raise WireError(f"stamps outside 0..2**53 ns: {stamps[0]}..{stamps[-1]}")
        values = [v for row in rows for v in row]
        if len(values) != self.width * len(rows):
            raise WireError(f"rows of {self.width} values expected")
        t = _Template(self._prefix)
        _STAMP.pack_into(t.buf, self._stamp, *divmod(stamps[-1], _NS))
        t.f64_values(values)
        t.f64_values(())
        t.f64_values([float(s) for s in stamps])
        return bytes(t.buf)


def read_rows(data: bytes) -> tuple[str, tuple[str, ...], list[int], list[tuple[float, ...]]]:
    """``(frame_id, names, stamps_ns, rows)`` of a batch's CDR bytes."""
    stamp_ns(data)  # checks the encapsulation
    frame_id, pos = _frame_id(data)
    names, pos = _strings(data, pos)
    values, pos = _f64_seq(data, pos)
    _, pos = _f64_seq(data, pos)
    stamps, _ = _f64_seq(data, pos)
    width = len(names)
    if width == 0 or len(values) != width * len(stamps):
        raise WireError(f"batch of {len(stamps)} stamps carries {len(values)} values of {width}")
    rows = [values[i : i + width] for i in range(0, len(values), width)]
    return frame_id, tuple(names), [int(s) for s in stamps], rows


class RowBatch:
    """Collects the rows of one stream and hands out full batches (``BATCH_STEPS`` rows, or
    fewer when the frame id changes or the stream ends)."""

    def __init__(self, names: Sequence[str], steps: int = BATCH_STEPS) -> None:
        self._names = tuple(names)
        self._steps = steps
        self._packers: dict[str, RowsPacker] = {}
        self._frame = ""
        self._stamps: list[int] = []
        self._rows: list[Sequence[float]] = []

    def add(self, stamp: int, row: Sequence[float], frame_id: str = "") -> list[bytes]:
        """Add one row; returns the batches completed by it (none, one, or two when the frame
        id changed)."""
        out = []
        if self._rows and frame_id != self._frame:
            out.append(self.flush())
        self._frame = frame_id
        self._stamps.append(stamp)
        self._rows.append(row)
        if len(self._rows) >= self._steps:
            out.append(self.flush())
        return [b for b in out if b is not None]

    def flush(self) -> bytes | None:
        """The rows collected so far as one batch (None when there are none)."""
        if not self._rows:
            return None
        packer = self._packers.get(self._frame)
        if packer is None:
            packer = self._packers[self._frame] = RowsPacker(self._names, self._frame)
        data = packer.pack(self._stamps, self._rows)
        self._stamps, self._rows = [], []
        return data

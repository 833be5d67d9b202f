"""CDR bytes of the loop's messages, packed and read with ``struct`` instead of rclpy objects.

Every step the loop publishes and takes a handful of small fixed-layout messages. Building an
rclpy message, converting it to C and serializing it, or taking one and converting it back to
Python objects, costs more than the numbers it carries; here a message is a template of its CDR
bytes (little endian, as Fast DDS writes it) with the numbers packed at fixed offsets, and the
readers take only the fields the nodes use. ``tests/test_wire.py`` checks the bytes both ways
against rclpy's own serializer, and the numbers cross unchanged (doubles are copied bit for bit),
so a run is identical to one with rclpy messages.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

_CDR_LE = b"\x00\x01\x00\x00"  # encapsulation: CDR little endian; alignment counts after it
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_F64 = struct.Struct("<d")
_NS = 1_000_000_000


class _Template:
    """The CDR bytes of one message shape, built field by field, with number offsets."""

    def __init__(self, prefix: bytes = _CDR_LE) -> None:
        self.buf = bytearray(prefix)

    def align(self, size: int) -> None:
        self.buf += b"\x00" * (-(len(self.buf) - 4) % size)

    def u32(self, value: int = 0) -> int:
        self.align(4)
        offset = len(self.buf)
        self.buf += _U32.pack(value)
        return offset

    def i32(self, value: int = 0) -> int:
        return self.u32(value & 0xFFFFFFFF)

    def f64(self) -> int:
        self.align(8)
        offset = len(self.buf)
        self.buf += _F64.pack(0.0)
        return offset

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.u32(len(data))
        self.buf += data

    def header(self, frame_id: str) -> int:
        """A std_msgs/Header; returns the offset of its stamp."""
        offset = self.u32()
        self.u32()
        self.string(frame_id)
        return offset

    def f64s(self, n: int) -> list[int]:
        self.u32(n)
        return [self.f64() for _ in range(n)]

    def f64_values(self, values: Sequence[float]) -> None:
        """A float64 sequence with its values (not offsets to fill in later)."""
        self.u32(len(values))
        if values:
            self.align(8)
            self.buf += struct.pack(f"<{len(values)}d", *values)


class Packer:
    """One message shape: :meth:`pack` returns its bytes with a stamp and numbers filled in.

    The numbers' offsets are contiguous runs only by accident of the layout, so each is packed
    at its own offset; the template is copied once per call (bytes are immutable for rclpy).
    """

    def __init__(self, template: _Template, stamp: int, numbers: Sequence[int]) -> None:
        self._buf = template.buf
        self._stamp = stamp
        self._numbers = list(numbers)

    def pack(self, stamp_ns: int, *values: float) -> bytes:
        """The message stamped ``stamp_ns`` (integer ns >= 0) carrying ``values`` in order."""
        buf = self._buf
        _STAMP.pack_into(buf, self._stamp, *divmod(stamp_ns, _NS))
        for offset, value in zip(self._numbers, values, strict=True):
            _F64.pack_into(buf, offset, value)
        return bytes(buf)


def clock() -> Packer:
    """rosgraph_msgs/Clock (no numbers besides the stamp)."""
    t = _Template()
    stamp = t.u32()
    t.u32()
    return Packer(t, stamp, [])


def vector3_stamped(frame_id: str) -> Packer:
    """geometry_msgs/Vector3Stamped carrying ``x`` (``y = z = 0``)."""
    t = _Template()
    stamp = t.header(frame_id)
    x = t.f64()
    t.f64()
    t.f64()
    return Packer(t, stamp, [x])


def joint_state(name: str) -> Packer:
    """sensor_msgs/JointState of one joint carrying position, velocity and effort."""
    t = _Template()
    stamp = t.header("")
    t.u32(1)
    t.string(name)
    numbers = [*t.f64s(1), *t.f64s(1), *t.f64s(1)]
    return Packer(t, stamp, numbers)


def named_values(names: Sequence[str], frame_id: str = "") -> Packer:
    """sensor_msgs/JointState carrying one position per name, velocity and effort empty (the
    controllers' signal bundle, the plant's ``/motor/state``)."""
    t = _Template()
    stamp = t.header(frame_id)
    t.u32(len(names))
    for name in names:
        t.string(name)
    numbers = t.f64s(len(names))
    t.f64s(0)
    t.f64s(0)
    return Packer(t, stamp, numbers)


def joint_trajectory(joint: str) -> Packer:
    """trajectory_msgs/JointTrajectory of one joint and one point carrying its position,
    velocity and acceleration (no effort, ``time_from_start`` 0)."""
    t = _Template()
    stamp = t.header("")
    t.u32(1)
    t.string(joint)
    t.u32(1)  # one point
    numbers = [*t.f64s(1), *t.f64s(1), *t.f64s(1)]
    t.f64s(0)
    t.i32(0)
    t.u32(0)
    return Packer(t, stamp, numbers)


# -- reading --------------------------------------------------------------------------------------
class WireError(ValueError):
    """Bytes that are not a little-endian CDR message of the expected shape."""


def _check(data: bytes) -> None:
    if data[:2] != _CDR_LE[:2]:
        raise WireError(f"not little-endian CDR (encapsulation {data[:4].hex()})")


def _frame_id(data: bytes) -> tuple[str, int]:
    """The ``header.frame_id`` of a message that starts with a Header, and where it ends."""
    (n,) = _U32.unpack_from(data, 12)
    return (data[16 : 16 + n - 1].decode() if n else ""), 16 + n


def _strings(data: bytes, pos: int) -> tuple[list[str], int]:
    """The string sequence at ``pos`` and where it ends."""
    pos += -(pos - 4) % 4
    (n,) = _U32.unpack_from(data, pos)
    pos += 4
    out = []
    for _ in range(n):
        pos += -(pos - 4) % 4
        (size,) = _U32.unpack_from(data, pos)
        out.append(data[pos + 4 : pos + 3 + size].decode())
        pos += 4 + size
    return out, pos


def _f64_seq(data: bytes, pos: int) -> tuple[tuple[float, ...], int]:
    """The float64 sequence at ``pos`` and where it ends."""
    pos += -(pos - 4) % 4
    (n,) = _U32.unpack_from(data, pos)
    pos += 4
    if n == 0:
        return (), pos
    pos += -(pos - 4) % 8
    return struct.unpack_from(f"<{n}d", data, pos), pos + 8 * n


def _first_f64(data: bytes, pos: int) -> tuple[float | None, int]:
    """The first double of a float64 sequence at ``pos`` (None when empty) and the end."""
    values, pos = _f64_seq(data, pos)
    return (values[0] if values else None), pos


def stamp_ns(data: bytes) -> int:
    """The stamp (ns) of a message that starts with a Header or a Time (Clock)."""
    _check(data)
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * _NS + nanosec


def vector3_frame_x(data: bytes) -> tuple[str, int, float]:
    """``(header.frame_id, stamp_ns, vector.x)`` of a geometry_msgs/Vector3Stamped."""
    ns = stamp_ns(data)
    frame_id, pos = _frame_id(data)
    pos += -(pos - 4) % 8
    return frame_id, ns, _F64.unpack_from(data, pos)[0]


class NamedValuesReader:
    """Reads bundles made by :func:`named_values`: ``(frame_id, stamp_ns, {name: value})``.

    The names of a stream do not change, so their bytes are parsed once per frame id length
    and afterwards only compared; the values are unpacked in one call.
    """

    def __init__(self) -> None:
        #: frame id length -> (names' bytes, names, values' offset after them, values' struct)
        self._layouts: dict[int, tuple[bytes, tuple[str, ...], int, struct.Struct]] = {}

    @staticmethod
    def _layout(data: bytes, pos: int) -> tuple[bytes, tuple[str, ...], int, struct.Struct]:
        names, cursor = _strings(data, pos)
        count_at = cursor + (-(cursor - 4) % 4)
        (count,) = _U32.unpack_from(data, count_at)
        if count != len(names):
            raise WireError(f"bundle of {len(names)} names carries {count} values")
        values_at = count_at + 4
        values_at += -(values_at - 4) % 8 if count else 0
        return data[pos:cursor], tuple(names), values_at - cursor, struct.Struct(f"<{count}d")

    def read(self, data: bytes) -> tuple[str, int, dict[str, float]]:
        """The frame id, stamp and named values of one bundle's CDR bytes."""
        ns = stamp_ns(data)
        frame_id, pos = _frame_id(data)
        n = pos - 16
        layout = self._layouts.get(n)
        if layout is None or data[pos : pos + len(layout[0])] != layout[0]:
            layout = self._layouts[n] = self._layout(data, pos)
        names_bytes, names, gap, values = layout
        numbers = values.unpack_from(data, pos + len(names_bytes) + gap)
        return frame_id, ns, dict(zip(names, numbers, strict=True))


def joint_trajectory_point(data: bytes) -> tuple[int, float, float, float]:
    """``(stamp_ns, positions[0], velocities[0], accelerations[0])`` of the first point of a
    trajectory_msgs/JointTrajectory."""
    ns = stamp_ns(data)
    _, pos = _strings(data, _frame_id(data)[1])
    pos += -(pos - 4) % 4
    (points,) = _U32.unpack_from(data, pos)
    if points == 0:
        raise WireError("JointTrajectory without a point")
    position, pos = _first_f64(data, pos + 4)
    velocity, pos = _first_f64(data, pos)
    accel, _ = _first_f64(data, pos)
    if position is None or velocity is None or accel is None:
        raise WireError("JointTrajectory point without position, velocity or acceleration")
    return ns, position, velocity, accel

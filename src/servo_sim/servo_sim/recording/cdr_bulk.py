"""CDR (little-endian, ROS 2) bytes of many fixed-layout messages at once, with numpy.

A message whose strings and sequence lengths are fixed has the same bytes at every step except
its numbers, which sit at fixed offsets. :class:`Layout` builds that template and the offsets
once; :meth:`Layout.fill` writes the numbers of ``n`` messages into an ``(n, size)`` array.
``tests/test_bag_bulk.py`` checks the bytes against ``rosbags``' serializer.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE: alignment counts from after these 4 bytes


class Layout:
    """The CDR template of one message shape and the offsets of its numeric fields."""

    def __init__(self) -> None:
        self._buf = bytearray(_ENCAPSULATION)
        self.fields: dict[str, tuple[int, str]] = {}

    def _align(self, size: int) -> None:
        pad = -(len(self._buf) - 4) % size
        self._buf += b"\x00" * pad

    def _number(self, name: str | None, dtype: str, size: int, value: float = 0) -> Layout:
        self._align(size)
        if name is not None:
            self.fields[name] = (len(self._buf), dtype)
        self._buf += np.array([value], dtype=dtype).tobytes()
        return self

    def u8(self, name: str | None, value: int = 0) -> Layout:
        """An unsigned byte."""
        return self._number(name, "<u1", 1, value)

    def i32(self, name: str | None, value: int = 0) -> Layout:
        """A signed 32-bit integer (``name`` None: the constant ``value``)."""
        return self._number(name, "<i4", 4, value)

    def u32(self, name: str | None, value: int = 0) -> Layout:
        """An unsigned 32-bit integer."""
        return self._number(name, "<u4", 4, value)

    def f64(self, name: str | None, value: float = 0.0) -> Layout:
        """A double."""
        return self._number(name, "<f8", 8, value)

    def string(self, text: str) -> Layout:
        """A constant string (length with its terminating NUL, then the bytes)."""
        data = text.encode() + b"\x00"
        self.u32(None, len(data))
        self._buf += data
        return self

    def strings(self, texts: Sequence[str]) -> Layout:
        """A constant sequence of strings."""
        self.u32(None, len(texts))
        for t in texts:
            self.string(t)
        return self

    def f64s(self, names: Sequence[str | None]) -> Layout:
        """A sequence of doubles of fixed length (``None`` entries: constant 0.0)."""
        self.u32(None, len(names))
        for name in names:
            self.f64(name)
        return self

    def stamp(self, prefix: str = "") -> Layout:
        """A builtin_interfaces/Time whose ``sec``/``nanosec`` are filled from a stamp in ns."""
        return self.i32(prefix + "sec").u32(prefix + "nanosec")

    @property
    def size(self) -> int:
        """Bytes per message."""
        return len(self._buf)

    def fill(self, n: int, values: Mapping[str, np.ndarray]) -> np.ndarray:
        """``(n, size)`` uint8: the template with each field set from ``values[name]``."""
        out = np.empty((n, self.size), dtype=np.uint8)
        out[:] = np.frombuffer(bytes(self._buf), dtype=np.uint8)
        for name, (offset, dtype) in self.fields.items():
            column = np.ascontiguousarray(values[name], dtype=dtype).reshape(n, 1)
            width = np.dtype(dtype).itemsize
            out[:, offset : offset + width] = column.view(np.uint8)
        return out


def stamps(ns: np.ndarray, prefix: str = "") -> dict[str, np.ndarray]:
    """``sec`` and ``nanosec`` columns of stamps given in integer nanoseconds."""
    sec, nanosec = np.divmod(np.asarray(ns, dtype=np.int64), 1_000_000_000)
    return {prefix + "sec": sec, prefix + "nanosec": nanosec}


def header(layout: Layout, frame_id: str = "") -> Layout:
    """A std_msgs/Header with a filled stamp and a constant frame id."""
    return layout.stamp().string(frame_id)


def clock() -> Layout:
    """rosgraph_msgs/Clock."""
    return Layout().stamp()


def vector3_stamped(frame_id: str) -> Layout:
    """geometry_msgs/Vector3Stamped with ``x`` filled, ``y = z = 0``."""
    return header(Layout(), frame_id).f64("x").f64(None).f64(None)


def joint_state(names: Sequence[str], empty: Sequence[str] = ()) -> Layout:
    """sensor_msgs/JointState: ``position``, ``velocity``, ``effort`` one value per name.

    The fields are ``position.<i>`` and so on; the sequences listed in ``empty`` have length 0.
    """
    layout = header(Layout()).strings(names)
    for seq in ("position", "velocity", "effort"):
        layout.f64s([] if seq in empty else [f"{seq}.{i}" for i in range(len(names))])
    return layout


def joint_trajectory(joint: str) -> Layout:
    """trajectory_msgs/JointTrajectory with one point (position, velocity, acceleration)."""
    layout = header(Layout()).strings([joint]).u32(None, 1)
    layout.f64s(["theta"]).f64s(["omega"]).f64s(["accel"]).f64s([])
    return layout.i32(None, 0).u32(None, 0)


def wrench_torque() -> Layout:
    """geometry_msgs/WrenchStamped with only ``torque.z`` filled."""
    layout = header(Layout())
    for _ in range(5):
        layout.f64(None)
    return layout.f64("torque_z")


def _status(layout: Layout, level: int, name: str, message: str, values) -> Layout:
    layout.u8(None, level).string(name).string(message).string("")
    layout.u32(None, len(values))
    for key, value in values:
        layout.string(key).string(value)
    return layout


def diagnostic_status(level: int, name: str, message: str, values) -> bytes:
    """One diagnostic_msgs/DiagnosticStatus (empty hardware id) with ``(key, value)`` pairs."""
    return _status(Layout(), level, name, message, values).fill(1, {})[0].tobytes()


def diagnostic_array(ns: int, level: int, name: str, message: str, values) -> bytes:
    """A diagnostic_msgs/DiagnosticArray at ``ns`` holding one status."""
    layout = _status(header(Layout()).u32(None, 1), level, name, message, values)
    return layout.fill(1, stamps(np.array([ns])))[0].tobytes()

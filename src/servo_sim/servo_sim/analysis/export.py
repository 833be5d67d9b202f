"""Export a recorded run as CSV: one row per plant step, keyed by the ``/joint_states`` stamp.

Columns are declared in :data:`COLUMNS` (name -> topic, field, join rule), so later signals are one
line each. A column whose topic has no message in the bag is omitted; ``t``, ``theta`` and
``omega`` are required. Values are written with ``repr`` (shortest round-trip form), so reading the
CSV back with ``float()`` gives the recorded float64 exactly; a step without a matching sample is
``nan``. The file is written to a temporary file beside the target and renamed into place; a
run's own files and an existing file (without ``overwrite``) are refused before anything is read.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import numpy as np

from motor_sim.topics import (
    APPLIED_LOAD_TORQUE,
    CURRENT,
    JOINT_STATES,
    LOAD_TORQUE,
    REFERENCE,
    TACH_VOLTAGE,
    VOLTAGE,
    VOLTAGE_COMMAND,
)
from servo_sim.recording.bag_reader import BagError, RunData, read_bag
from servo_sim.results.outputs import check_output_file


class Join(Enum):
    """How a topic's samples are matched to the plant step with stamp t."""

    KEY = "key"  # the row key itself: /joint_states, one row per message
    EXACT = "exact"  # the sample whose header stamp equals t (the last one if several); else nan
    HOLD = "hold"  # zero-order hold: the latest sample with stamp <= t; nan before the first


@dataclass(frozen=True)
class Column:
    """One CSV column: ``field`` of the Series of ``topic``, joined by ``join``."""

    name: str
    topic: str
    field: str
    join: Join
    unit: str
    required: bool = False


COLUMNS: tuple[Column, ...] = (
    Column("t", JOINT_STATES, "stamp", Join.KEY, "s", required=True),
    Column("theta", JOINT_STATES, "position", Join.KEY, "rad", required=True),
    Column("omega", JOINT_STATES, "velocity", Join.KEY, "rad/s", required=True),
    Column("current", CURRENT, "value", Join.EXACT, "A"),
    Column("tach_voltage", TACH_VOLTAGE, "value", Join.EXACT, "V"),
    Column("voltage", VOLTAGE, "value", Join.EXACT, "V"),
    Column("voltage_command", VOLTAGE_COMMAND, "value", Join.EXACT, "V"),
    Column("load_torque", LOAD_TORQUE, "torque_z", Join.HOLD, "N m"),
    Column("theta_ref", REFERENCE, "positions", Join.EXACT, "rad"),
    Column("omega_ref", REFERENCE, "velocities", Join.EXACT, "rad/s"),
    Column("accel_ref", REFERENCE, "accelerations", Join.EXACT, "rad/s^2"),
)

#: Signals of the active controller exported per step (topic ``/<controller>/<name>``), in order;
#: the unit depends on the law (for PID: that of its feedback channel).
CONTROLLER_SIGNALS = (
    ("error", "rad | V"),
    ("error_rate", "rad/s | V/s"),
    ("sliding_surface", "rad/s"),
    ("inertia_estimate", "V s^2/rad | kg m^2"),
    ("u_a", "V"),
    ("u_s1", "V"),
    ("u_s2", "V"),
)


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_csv` wrote."""

    csv_path: Path
    columns: tuple[str, ...]
    rows: int
    truncated: bool  # the bag was truncated; the CSV holds what could be recovered


def build_table(run: RunData, columns: tuple[Column, ...] = COLUMNS) -> dict[str, np.ndarray]:
    """Column name -> float64 array (one entry per ``/joint_states`` message), in column order.

    Raises
    ------
    BagError
        A required column's topic has no message in the bag.
    """
    key = run.series.get(JOINT_STATES)
    if key is None or len(key) == 0:
        raise BagError(f"{run.path}: no {JOINT_STATES} messages; cannot build per-step rows")
    table: dict[str, np.ndarray] = {}
    for column in columns:
        if not run.has_data(column.topic):
            if column.required:
                raise BagError(f"{run.path}: column {column.name!r} needs {column.topic}")
            continue
        source = run.series[column.topic]
        values = np.asarray(source[column.field], dtype=np.float64)
        if column.join is Join.KEY:
            if column.topic != JOINT_STATES:
                raise ValueError(f"column {column.name!r}: only {JOINT_STATES} can be the key")
            table[column.name] = values
        elif column.name == "voltage_command" and any(source.frame_ids):
            continue
        else:
            table[column.name] = _join(key.stamp_ns, source.stamp_ns, values, column.join)
    if "load_torque" not in table and run.has_data(APPLIED_LOAD_TORQUE):
        applied = run.series[APPLIED_LOAD_TORQUE]
        table["load_torque"] = _join(key.stamp_ns, applied.stamp_ns, applied["torque_z"], Join.HOLD)
    if "voltage" in table:
        # /motor/voltage at t_k+1 reports the voltage held over [t_k, t_k+1): shift it so a row
        # holds the state at t, the command answering it and the voltage applied from t on.
        table["voltage"] = np.append(table["voltage"][1:], np.nan)
    _add_controller_columns(run, key.stamp_ns, table)
    return {name: table[name] for name in _ordered(table)}


def _ordered(table: dict) -> list[str]:
    names = [c.name for c in COLUMNS] + ["controller"] + [n for n, _ in CONTROLLER_SIGNALS]
    return [n for n in names if n in table] + [n for n in table if n not in names]


def active_sources(run: RunData, t_ns: np.ndarray) -> np.ndarray | None:
    """Per step, the node whose command the plant applied from that step on.

    The applied voltage of step k+1 carries (in ``header.frame_id``) the source of the command
    held over [t_k, t_k+1); the last step repeats the one before.
    """
    if not run.has_data(VOLTAGE) or not any(run.series[VOLTAGE].frame_ids):
        return None
    voltage = run.series[VOLTAGE]
    by_stamp = dict(zip(voltage.stamp_ns.tolist(), voltage.frame_ids, strict=True))
    later = [by_stamp.get(int(t), "") for t in t_ns[1:]]
    sources = np.array([*later, later[-1] if later else ""], dtype=object)
    return sources


def _select(
    series,
    t_ns: np.ndarray,
    sources: np.ndarray,
    field: str = "value",
    by_frame: bool = False,
    topic_of=None,
    run: RunData | None = None,
) -> np.ndarray:
    out = np.full(len(t_ns), np.nan)
    if by_frame:
        for source in set(sources.tolist()):
            mask = np.array([f == source for f in series.frame_ids])
            rows = sources == source
            if mask.any():
                out[rows] = _join(
                    t_ns[rows], series.stamp_ns[mask], series[field][mask], Join.EXACT
                )
        return out
    for source in set(sources.tolist()):
        topic = topic_of(source)
        if run is not None and run.has_data(topic):
            s = run.series[topic]
            rows = sources == source
            out[rows] = _join(t_ns[rows], s.stamp_ns, s["value"], Join.EXACT)
    return out


def _add_controller_columns(run: RunData, t_ns: np.ndarray, table: dict) -> None:
    """``voltage_command`` of the active source, ``controller`` and the active law's signals."""
    sources = active_sources(run, t_ns)
    if sources is None:
        return
    if run.has_data(VOLTAGE_COMMAND) and any(run.series[VOLTAGE_COMMAND].frame_ids):
        table["voltage_command"] = _select(
            run.series[VOLTAGE_COMMAND], t_ns, sources, by_frame=True
        )
    table["controller"] = sources
    for name, _ in CONTROLLER_SIGNALS:
        values = _select(None, t_ns, sources, topic_of=lambda src, n=name: f"/{src}/{n}", run=run)
        if np.isfinite(values).any():
            table[name] = values


def _join(t_ns: np.ndarray, stamp_ns: np.ndarray, values: np.ndarray, join: Join) -> np.ndarray:
    """Values at the key stamps ``t_ns`` (int64 ns) by exact match or zero-order hold."""
    order = np.argsort(stamp_ns, kind="stable")  # stable: among equal stamps, the last received
    stamps, values = stamp_ns[order], values[order]
    index = np.searchsorted(stamps, t_ns, side="right") - 1
    valid = index >= 0
    if join is Join.EXACT:
        valid &= stamps[np.clip(index, 0, None)] == t_ns
    out = np.full(len(t_ns), np.nan)
    out[valid] = values[index[valid]]
    return out


def export_csv(
    bag_path: str | Path,
    csv_path: str | Path,
    columns: tuple[Column, ...] = COLUMNS,
    overwrite: bool = False,
) -> ExportResult:
    """Write the per-step CSV of the bag at ``bag_path`` to ``csv_path`` atomically.

    ``csv_path`` is checked before the bag is read: never a run's own file or a path in a bag
    (:func:`servo_sim.results.outputs.protected`), an existing file only with ``overwrite``.

    Raises
    ------
    OutputError
        ``csv_path`` may not be written. Nothing is read or written then.
    BagError
        The bag cannot be read (see :func:`servo_sim.recording.bag_reader.read_bag`) or lacks
        ``/joint_states``. Nothing is written then.
    """
    csv_path = check_output_file(csv_path, overwrite, "--csv")
    run = read_bag(bag_path)
    table = build_table(run, columns)
    write_csv_atomic(csv_path, table)
    rows = len(next(iter(table.values())))
    return ExportResult(csv_path, tuple(table), rows, run.truncated)


def _cell(value: object) -> str:
    """A CSV cell: floats by repr (exact round trip), names as they are."""
    return value if isinstance(value, str) else repr(value)


def write_csv_atomic(csv_path: Path, table: dict[str, np.ndarray]) -> None:
    """Write ``table`` (equal-length columns) as CSV via a temporary file and a rename."""
    names = list(table)
    columns = [table[name].tolist() for name in names]  # Python floats: repr round-trips
    fd, tmp = tempfile.mkstemp(prefix=f".{csv_path.name}.", suffix=".tmp", dir=csv_path.parent)
    try:
        os.fchmod(fd, 0o644)  # mkstemp creates 0600; a CSV is for everyone to read
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as out:
            out.write(",".join(names) + "\n")
            out.writelines(",".join(map(_cell, row)) + "\n" for row in zip(*columns, strict=True))
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, csv_path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise

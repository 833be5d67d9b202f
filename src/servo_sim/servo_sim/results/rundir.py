"""A run's directory: refusing to overwrite, and ``run.json`` describing what ran."""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

from motor_sim import models, nodes
from servo_sim.errors import ServoSimError

RUN_JSON = "run.json"
_VERSIONED = (
    "ros-rclpy",
    "ros-jazzy-rclpy",
    "rosbags",
    "numpy",
    "scipy",
    "sympy",
    "motor_sim",
    "controllers",
    "servo_sim",
)


class OutputError(ServoSimError, ValueError):
    """The output directory cannot be used; the message says why and what to do."""


def prepare_output(out: Path, overwrite: bool, marker: str = RUN_JSON) -> Path:
    """Create ``out``; existing output is refused unless ``overwrite``, anything else always.

    ``marker`` is the file that shows a directory is servo-sim output (``run.json`` of a run,
    ``REPORT.md`` of a reproduction), so ``--overwrite`` never deletes a foreign directory.
    """
    out = Path(out)
    if out.exists():
        if not overwrite:
            raise OutputError(f"{out}: already exists; choose another --out or pass --overwrite")
        is_run = (out / marker).is_file() or (out / "bag").is_dir()
        if not out.is_dir() or not (is_run or not any(out.iterdir())):
            raise OutputError(f"{out}: exists and is not a servo-sim run; refusing to delete it")
        shutil.rmtree(out.resolve())
    out.mkdir(parents=True)
    return out


def plant_outputs(exp: Any) -> tuple[str, ...]:
    """Output names of the experiment's plant equations."""
    s = exp.plant_settings
    return models.equations(s.model_file, s.model_values, s.plant_equations).output_names


def versions() -> dict[str, str]:
    """Versions of Python, the platform, the key packages and the git commit."""
    found = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in _VERSIONED:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
            timeout=5,
            check=False,
        )
        if commit.returncode == 0:
            found["git_commit"] = commit.stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        pass
    return found


def summary(
    exp: Any,
    mode: str,
    parameters: dict,
    domain_id: int | None,
    started: float,
    wall: float,
    plant_end: dict,
    recorder_end: dict,
    exit_codes: dict | None = None,
    interrupted: bool = False,
    failure: str | None = None,
    interrupted_by: str | None = None,
) -> dict[str, Any]:
    """The content of ``run.json``: what ran, with which parameters and versions, and counts.

    ``interrupted_by`` names the signal that stopped the run early (``"SIGTERM"``); None when
    it was not stopped, or was stopped by its caller (the lab's Stop button).
    """
    return {
        "experiment": {
            "name": exp.name,
            "path": str(exp.path),
            "description": exp.description,
            "variant": exp.variant,
            "content": exp.raw,
        },
        "mode": mode,
        "parameters": parameters,
        "model_values": dict(exp.plant_settings.model_values),
        "controller": exp.controller_info(),
        "controllers": [c.node for c in exp.controllers],
        "events": [e.as_dict() for e in exp.events],
        "versions": versions(),
        "ros_domain_id": domain_id,
        "started_unix": started,
        "wall_time": wall,
        "steps": plant_end.get("steps", 0),
        "sim_time": plant_end.get("t", 0.0),
        "command_timeouts": plant_end.get("command_timeouts"),
        "rejected_commands": plant_end.get("rejected_commands"),
        "clamped_commands": plant_end.get("clamped_commands"),
        # the drive torque against the gear's continuous rating (motor_sim.torque_rating)
        "torque_rating": plant_end.get("torque_rating"),
        # realtime runs: steps more than a period late, and the plant's own step wake-up jitter
        "late_steps": plant_end.get("late_steps"),
        "wake_jitter_us": plant_end.get("wake_jitter_us"),
        # the CPUs the plant ran on (lockstep: one core, shared with its drivers)
        "plant_cpus": plant_end.get("cpus"),
        "published_counts": plant_end.get("counts", {}),
        "message_counts": recorder_end.get("counts", {}),
        "recording_complete": recorder_end.get("complete", False),
        "exit_codes": exit_codes or {},
        "interrupted": interrupted,
        "interrupted_by": interrupted_by,
        "failure": failure,
    }


def summarize(
    exp: Any,
    procs: dict,
    params: dict,
    domain_id: int | None,
    started: float,
    wall: float,
    mode: str,
    interrupted: bool = False,
    failure: str | None = None,
    interrupted_by: str | None = None,
) -> dict[str, Any]:
    """``run.json`` of a run through ROS processes, from the events the nodes printed."""

    def last(node: str, event: str) -> dict:
        found = [e for e in getattr(procs.get(node), "events", []) if e.get("event") == event]
        return found[-1] if found else {}

    return summary(
        exp,
        mode,
        params,
        domain_id,
        started,
        wall,
        plant_end=last(nodes.PLANT, "plant_finished"),
        recorder_end=last(nodes.RECORDER, "recorder_finished"),
        exit_codes={name: p.poll() for name, p in procs.items()},
        interrupted=interrupted,
        failure=failure,
        interrupted_by=interrupted_by,
    )


def write_json_atomic(path: Path, content: Any) -> None:
    """Write ``content`` as JSON to ``path`` through a temporary file and a rename."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(content, f, indent=2, default=str)
        f.write("\n")
    os.replace(tmp, path)


def write_run_json(out: Path, summary: dict[str, Any]) -> None:
    """Write ``run.json`` atomically."""
    write_json_atomic(out / RUN_JSON, summary)

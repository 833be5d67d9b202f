"""The analysis commands and the in-process loop need no ROS: with rclpy and every ROS message
package unimportable, ``servo-sim run --in-process``, ``export``, ``metrics`` and ``plot`` still
work and give the same numbers."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import yaml

from servo_sim.analysis.loaded_run import load_run, run_metrics
from servo_sim.paths import config_dir

#: What a machine without ROS lacks: rclpy and the message packages (their submodules too).
ROS_PACKAGES = (
    "rclpy",
    "rcl_interfaces",
    "builtin_interfaces",
    "diagnostic_msgs",
    "geometry_msgs",
    "rosgraph_msgs",
    "sensor_msgs",
    "std_msgs",
    "trajectory_msgs",
)

#: Prepended to the child's code: every ROS package raises ImportError, as on a machine without it.
BLOCK_ROS = f"""
import sys
for name in {ROS_PACKAGES!r}:
    sys.modules[name] = None
"""


def _without_ros(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", BLOCK_ROS + code],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def _experiment(directory: Path) -> Path:
    """The shipped open-loop step, 0.2 s long, with absolute paths."""
    source = config_dir() / "experiments" / "open_loop_step.yaml"
    data = yaml.safe_load(source.read_text())
    for key in ("model", "parameters"):
        if key in data:
            data[key] = str((source.parent / data[key]).resolve())
    data["duration"] = 0.2
    path = directory / "step.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_the_block_really_makes_rclpy_unimportable():
    proc = _without_ros("import rclpy\n")
    assert proc.returncode == 1
    assert "ModuleNotFoundError" in proc.stderr or "ImportError" in proc.stderr


def test_in_process_run_export_metrics_and_plot_without_ros(tmp_path):
    experiment = _experiment(tmp_path)
    run, csv, plots = tmp_path / "run", tmp_path / "step.csv", tmp_path / "plots"
    proc = _without_ros(
        f"""
from servo_sim.cli import main
for argv in (
    ["run", {str(experiment)!r}, "--out", {str(run)!r}, "--in-process", "--no-progress"],
    ["export", {str(run / "bag")!r}, "--csv", {str(csv)!r}],
    ["metrics", "--json", {str(run)!r}],
    ["plot", {str(run)!r}, "--out", {str(plots)!r}],
):
    code = main(argv)
    assert code == 0, (argv, code)
loaded = sorted(m for m in sys.modules if m.split(".")[0] in {ROS_PACKAGES!r})
assert all(sys.modules[m] is None for m in loaded), loaded
"""
    )
    assert proc.returncode == 0, proc.stderr
    assert csv.read_text().splitlines()[0].startswith("t,")
    assert len(csv.read_text().splitlines()) == 1 + 201  # header + steps 0..200 of 1 ms
    assert sorted(p.name for p in plots.glob("*.png"))
    start = proc.stdout.index("{")
    metrics, _ = json.JSONDecoder().raw_decode(proc.stdout[start:])
    run_loaded = load_run(run)
    assert metrics == {run_loaded.name: json.loads(json.dumps(run_metrics(run_loaded)))}

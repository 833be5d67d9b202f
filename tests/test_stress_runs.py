"""The stress script: short runs in a row beside a CPU hog, every node exits on its own."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "stress_runs.py"


@pytest.mark.deadline(240)
def test_short_runs_in_a_row_beside_a_hog_end_without_stopping_a_node(ros_env, tmp_path) -> None:
    keep = tmp_path / "kept"  # a run with a stuck node is kept here, not in the temp directory
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--runs", "3", "--sweeps", "0", "--hog", "--timeout", "60",
         "--keep", str(keep)],
        capture_output=True, text=True, env=ros_env, timeout=200,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 of 3 runs had a node that did not exit on its own" in done.stdout
    # Every node's exit after the plant finished is reported, each within the grace.
    assert "motor_sim" in done.stdout and "reference_generator" in done.stdout

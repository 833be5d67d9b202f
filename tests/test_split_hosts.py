"""Plant and controllers on two network hosts (namespaces joined by a veth pair, discovery by
ROS_STATIC_PEERS): the loop closes and gives the single-host samples."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from servo_sim.analysis.export import build_table
from servo_sim.recording.bag_reader import read_bag

ROOT = Path(__file__).resolve().parents[1]
SERVO_SIM = Path(sys.executable).parent / "servo-sim"


def _namespaces_permitted() -> str | None:
    """None if network namespaces can be made here, else the reason they cannot."""
    probe = f"ssprobe{os.getpid()}"
    try:
        made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    except FileNotFoundError:
        return "the 'ip' command (iproute2) is not installed"
    if made.returncode != 0:
        return f"network namespaces are not permitted here: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


REASON = _namespaces_permitted()


@pytest.mark.skipif(REASON is not None, reason=REASON or "")
def test_split_hosts_run_equals_the_single_host_run(tmp_path: Path) -> None:
    exp = tmp_path / "smc.yaml"
    exp.write_text(f"""
name: split
model: {ROOT / "config/models/inertia.yaml"}
duration: 0.5
plant: {{period: 0.001, saturation_enabled: false, initial_position: 0.3, initial_velocity: 1.0}}
reference: {{quantity: theta, profile: {{type: sine, amplitude: 1.0, angular_frequency: 1.0}}}}
controllers:
  - type: smc
    gains: {{c: 0.5, k: 0.5, inertia: 1.0}}
""")
    split = subprocess.run(
        [
            str(SERVO_SIM),
            "run",
            str(exp),
            "--out",
            str(tmp_path / "split"),
            "--split-hosts",
            "--no-progress",
            "--timeout",
            "120",
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert split.returncode == 0, split.stderr
    local = subprocess.run(
        [
            str(SERVO_SIM),
            "run",
            str(exp),
            "--out",
            str(tmp_path / "local"),
            "--in-process",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
    )
    assert local.returncode == 0, local.stderr
    a = build_table(read_bag(tmp_path / "split" / "bag"))
    b = build_table(read_bag(tmp_path / "local" / "bag"))
    assert list(a) == list(b)
    for name in a:
        if name == "controller":
            assert list(a[name]) == list(b[name])
        else:
            np.testing.assert_array_equal(a[name], b[name])
    params = (tmp_path / "split" / "params" / "motor_sim.yaml").read_text()
    assert "model_file" in params
    leftover = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert "ss" not in " ".join(
        w for w in leftover.split() if w.startswith("ss") and w.endswith(("p", "c"))
    )

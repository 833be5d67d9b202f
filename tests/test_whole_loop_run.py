"""Fig 9 as one bond graph through ``servo-sim run``: the closed-loop model is the plant, no
controller node; the bag's speed is the exact step response of the independent block-form loop,
and ``servo-sim tf`` of the model is that loop's transfer function."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.linalg import expm

from servo_sim.analysis.export import build_table
from servo_sim.cli import main
from servo_sim.recording.bag_reader import read_bag
from tests.test_bondgraph_signals import _block_loop, _tf_of

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENT = ROOT / "config" / "experiments" / "pid_speed_loop_whole.yaml"
LOOP = ROOT / "config" / "models" / "pid_speed_loop.yaml"


def _motor_values() -> dict[str, float]:
    from motor_sim.bondgraph import load_model

    return load_model(LOOP).resolve_values({"k_i": 400.0})


def test_whole_loop_run_is_the_exact_step_response(tmp_path: Path, capsys) -> None:
    assert main(["run", str(EXPERIMENT), "--out", str(tmp_path / "run"), "--in-process"]) == 0
    capsys.readouterr()
    table = build_table(read_bag(tmp_path / "run" / "bag"))
    a, b, c = _block_loop(400.0, _motor_values())
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n] = a, b[:, 0]
    t = table["t"]
    exact = np.array([(c @ expm(m * tk)[:n, n])[0] for tk in t])  # unit step from rest
    assert len(t) == 301 and np.max(exact) > 1.05  # the loop overshoots (k_i = 400)
    assert np.max(np.abs(table["omega"] - exact)) <= 1e-9


def test_tf_cli_of_the_loop_is_the_block_loop(capsys) -> None:
    argv = ["tf", str(LOOP), "--input", "v_ref", "--output", "omega", "--set", "k_i=400", "--json"]
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    num, den = _tf_of(*_block_loop(400.0, _motor_values()))
    np.testing.assert_allclose(got["den"], den, rtol=1e-9)
    np.testing.assert_allclose(got["num"], num[-len(got["num"]) :], rtol=1e-9)

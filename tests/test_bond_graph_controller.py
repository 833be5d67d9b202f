"""The op-amp PID bond graph as a sampled controller: equal to the block-form PID discretized by
the same rule, its measured difference to today's pid_controller, bad gains, and one ROS run
(``bond_graph_controller`` node) that is bit-identical to the in-process loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.signal import cont2discrete

from controllers.base import GainError
from controllers.bond_graph import BondGraphGains
from servo_sim.analysis.export import build_table
from servo_sim.experiment import load_experiments
from servo_sim.recording.bag_reader import read_bag
from servo_sim.sim.loop import simulate
from tests.test_ros_runs import servo_sim_run, trimmed_experiment

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "config" / "experiments"
KP, KD, T = 1.0, 0.01, 1e-3


def _runs(name: str) -> list:
    return [simulate(e) for e in load_experiments(EXPERIMENTS / f"{name}.yaml")]


def _block_zoh_pid(ki: float, errors: np.ndarray, h: float) -> np.ndarray:
    """Block-form PID (integral and filter states) discretized by c2d-zoh, fed ``errors``."""
    a = np.array([[0.0, 0.0], [0.0, -1.0 / T]])
    b = np.array([[1.0], [1.0 / T]])
    c = np.array([[ki, -KD / T]])
    d = np.array([[KP + KD / T]])
    phi, gamma, cd, dd, _ = cont2discrete((a, b, c, d), h, method="zoh")
    z = np.zeros(2)
    out = np.empty(len(errors))
    for k, e in enumerate(errors):
        if k:
            z = phi @ z + gamma[:, 0] * errors[k - 1]
        out[k] = (cd @ z)[0] + dd[0, 0] * e
    return out


@pytest.fixture(scope="module")
def bond_graph_runs():
    return _runs("pid_speed_bond_graph")


def _errors(trace) -> np.ndarray:
    return trace.reference["omega"] - trace.plant["tach_voltage"]  # tach constant 1 V s/rad


@pytest.mark.parametrize("index", range(4))
def test_sampled_bond_graph_pid_equals_block_pid_under_the_same_rule(bond_graph_runs, index):
    ki = (100.0, 200.0, 400.0, 800.0)[index]
    trace = bond_graph_runs[index]
    u = trace.commands["bond_graph_controller"]
    block = _block_zoh_pid(ki, _errors(trace), 1e-3)
    assert np.max(np.abs(u - block)) <= 1e-12 * np.max(np.abs(u))
    # and the check fails for a block PID with another k_i
    assert np.max(np.abs(u - _block_zoh_pid(2 * ki, _errors(trace), 1e-3))) > 1e-3


def test_difference_to_the_block_pid_controller_is_the_sampling_rule(bond_graph_runs) -> None:
    """Today's pid_controller applies no derivative kick on the first sample and integrates by
    backward rectangles: the speeds differ by a sampling effect of a few tenths of a rad/s."""
    block_runs = _runs("pid_speed_ki_sweep")
    diffs = []
    for bg, block in zip(bond_graph_runs, block_runs, strict=True):
        u_bg = bg.commands["bond_graph_controller"]
        u_block = block.commands["pid_controller"]
        assert u_bg[0] == pytest.approx(KP + KD / T, rel=1e-12)  # the zoh D-kick, 11 V
        assert u_block[0] == pytest.approx(KP, rel=1e-12)  # no D action on the first sample
        diffs.append(float(np.max(np.abs(bg.plant["omega"] - block.plant["omega"]))))
    assert all(0.05 < d < 0.5 for d in diffs), diffs


def test_controller_signals_are_the_models_outputs(bond_graph_runs) -> None:
    trace = bond_graph_runs[0]
    signals = trace.signals["bond_graph_controller"]
    np.testing.assert_allclose(signals["e"], _errors(trace), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(signals["u"], trace.commands["bond_graph_controller"])
    total = signals["p_term"] + signals["i_term"] + signals["d_term"]
    np.testing.assert_allclose(total, signals["u"], rtol=1e-12, atol=1e-12)


MODEL = str(ROOT / "config" / "models" / "pid_opamp.yaml")


@pytest.mark.parametrize(
    ("changes", "gain", "text"),
    [
        ({"inputs": "err = omega_d"}, "inputs", "has no input 'err'"),
        ({"inputs": "error = speed"}, "inputs", "undefined name(s) 'speed'"),
        ({"command": "v"}, "command", "has no output 'v'"),
        ({"parameters": "k_x=1"}, "parameters", "has no parameter(s) 'k_x'"),
        ({"parameters": "k_i=-1"}, "parameters", "outside its range"),
        ({"model_file": "/nonexistent.yaml"}, "model_file", "cannot read model file"),
        ({"inputs": 7.0}, "inputs", "must be a string"),
    ],
)
def test_bad_gains_name_the_gain(changes, gain, text) -> None:
    fields = {"model_file": MODEL, "inputs": "error = omega_d - omega", **changes}
    with pytest.raises(GainError) as err:
        BondGraphGains.from_mapping(fields)
    assert f"BondGraphGains.{gain} = " in str(err.value)
    assert text in str(err.value)


def test_ros_node_run_is_bit_identical_to_in_process(tmp_path: Path) -> None:
    source = EXPERIMENTS / "pid_speed_bond_graph.yaml"
    data = yaml.safe_load(source.read_text())
    gains = data["controllers"][0]["gains"]
    gains["model_file"] = str((source.parent / gains["model_file"]).resolve())
    experiment = trimmed_experiment(
        "pid_speed_bond_graph", tmp_path, 0.15, sweep=None, controllers=data["controllers"]
    )
    ros, local = tmp_path / "ros", tmp_path / "local"
    assert servo_sim_run(experiment, ros, "--timeout", "60") == 0  # reserves its own domain
    assert servo_sim_run(experiment, local, "--in-process") == 0
    ros_run, local_run = read_bag(ros / "bag"), read_bag(local / "bag")
    a, b = build_table(ros_run), build_table(local_run)
    assert list(a) == list(b) and len(a["t"]) == 151
    for column, values in b.items():
        if values.dtype == object:
            assert a[column].tolist() == values.tolist()
        else:
            np.testing.assert_array_equal(a[column], values, err_msg=column)
    assert set(a["controller"].tolist()) == {"bond_graph_controller"}
    for name in ("u", "e", "i_term"):  # the node's /<node>/signals crossed DDS into the bag
        topic = f"/bond_graph_controller/{name}"
        np.testing.assert_array_equal(
            ros_run.series[topic]["value"], local_run.series[topic]["value"]
        )
    assert np.ptp(ros_run.series["/bond_graph_controller/u"]["value"]) > 1.0


def test_bond_graph_controller_is_swapped_in_by_command_source(tmp_path: Path) -> None:
    """Block PID and op-amp PID run side by side; a swap event hands the plant to the bond graph,
    and from that step on the plant applies the bond graph's commands."""
    source = EXPERIMENTS / "pid_speed_bond_graph.yaml"
    data = yaml.safe_load(source.read_text())
    data["controllers"][0]["gains"]["model_file"] = str(
        (source.parent / data["controllers"][0]["gains"]["model_file"]).resolve()
    )
    block = {"type": "pid", "gains": {"kp": 1.0, "ki": 100.0, "kd": 0.01}}
    path = trimmed_experiment(
        "pid_speed_bond_graph",
        tmp_path,
        0.1,
        sweep=None,
        controllers=[block, data["controllers"][0]],
        events=[{"t": 0.05, "kind": "swap", "controller": "bond_graph_controller"}],
    )
    trace = simulate(load_experiments(path)[0])
    k = trace.source.index("bond_graph_controller")
    assert trace.stamp_ns[k] == 51_000_000  # the step after the swap at 0.05 s
    assert set(trace.source[1:k]) == {"pid_controller"}
    np.testing.assert_array_equal(
        trace.plant["voltage"][k:], trace.commands["bond_graph_controller"][k - 1 : -1]
    )

"""``servo-sim tf`` and ``servo-sim graph --block-diagram``: the frequency and block views of a
bond graph, checked against transfer functions computed independently of the bond graph."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from motor_sim.bondgraph import load_model
from motor_sim.bondgraph.block_diagram import block_diagram
from motor_sim.bondgraph.causality import assign_causality
from motor_sim.ode import dc_motor_ode
from servo_sim.cli import main

MODELS = Path(__file__).resolve().parents[1] / "config" / "models"


def _tf_json(capsys, *argv: str) -> dict:
    assert main(["tf", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_tf_of_the_opamp_pid_is_the_pid_with_filter(capsys) -> None:
    kp, ki, kd, t = 1.0, 100.0, 0.01, 1e-3  # the paper's gains (Fig 10, k_i = 100)
    got = _tf_json(capsys, str(MODELS / "pid_opamp.yaml"), "--input", "error", "--output", "u")
    # (kp + ki/s + kd s/(T s + 1)) = ((kp T + kd) s^2 + (kp + ki T) s + ki) / (T s^2 + s)
    np.testing.assert_allclose(
        got["num"], [(kp * t + kd) / t, (kp + ki * t) / t, ki / t], rtol=1e-14
    )
    np.testing.assert_allclose(got["den"], [1.0, 1.0 / t, 0.0], rtol=1e-14)


def test_tf_of_the_motor_is_the_hand_written_odes(capsys) -> None:
    import control

    model = load_model(MODELS / "dc_motor.yaml")
    ode = dc_motor_ode(model.defaults())
    sys = control.ss(ode.A, ode.B[:, [0]], ode.C[[ode.output_index("omega")], :], 0)
    ref = control.minreal(control.ss2tf(sys), verbose=False)
    num, den = ref.num[0][0] / ref.den[0][0][0], ref.den[0][0] / ref.den[0][0][0]
    num = num[np.flatnonzero(np.abs(num) > 1e-12 * np.abs(num).max())[0] :]  # ss2tf round-off
    got = _tf_json(capsys, str(MODELS / "dc_motor.yaml"), "--input", "voltage", "--output", "omega")
    np.testing.assert_allclose(got["den"], den, rtol=1e-9)
    np.testing.assert_allclose(got["num"], num, rtol=1e-9)


def test_tf_sweep_loop_gain_and_bode(capsys, tmp_path: Path) -> None:
    png = tmp_path / "bode.png"
    argv = [str(MODELS / "pid_speed_loop.yaml"), "--input", "v_ref", "--output", "omega"]
    argv += ["--loop-gain", "v_t", "--sweep", "k_i=100,800", "--bode", str(png)]
    got = _tf_json(capsys, *argv)
    assert [g["values"] for g in got] == [{"k_i": 100.0}] * 2 + [{"k_i": 800.0}] * 2
    closed, loop = got[0], got[1]
    # T = L / (1 + L) with unit tach: same numerator, den_T = den_L + num_L.
    np.testing.assert_allclose(closed["num"], loop["num"], rtol=1e-12)
    padded = np.concatenate([np.zeros(len(loop["den"]) - len(loop["num"])), loop["num"]])
    np.testing.assert_allclose(closed["den"], np.add(loop["den"], padded), rtol=1e-12)
    assert png.stat().st_size > 10_000


def test_tf_bad_names_are_one_line_errors(capsys) -> None:
    code = main(["tf", str(MODELS / "pid_opamp.yaml"), "--input", "nope", "--output", "u"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "no input 'nope'" in err


@pytest.mark.parametrize("name", ["pid_opamp", "pid_speed_loop", "dc_motor"])
def test_block_diagram_follows_the_causal_strokes(name: str) -> None:
    model = load_model(MODELS / f"{name}.yaml")
    causal = assign_causality(model)
    diagram = block_diagram(model)
    integrators = [b.name for b in diagram.blocks if b.kind == "integrator"]
    assert integrators == list(causal.integral_storages())
    assert sum(b.kind == "sum" for b in diagram.blocks) == sum(
        e.kind.is_junction for e in model.elements.values()
    )
    for bond in model.bonds:  # effort from the imposer to the stroke end, flow back
        stroke = causal.stroke_end[bond.name]
        efforts = [a for a in diagram.arrows if a.label == f"e{bond.name[1:]}"]
        flows = [a for a in diagram.arrows if a.label == f"f{bond.name[1:]}"]
        assert [(a.tail, a.head) for a in efforts] == [(bond.other(stroke), stroke)]
        assert [(a.tail, a.head) for a in flows] == [(stroke, bond.other(stroke))]


def test_graph_cli_draws_both_pictures(tmp_path: Path, capsys) -> None:
    model = str(MODELS / "pid_opamp.yaml")
    assert main(["graph", model, "--out", str(tmp_path / "g.png")]) == 0
    assert main(["graph", model, "--block-diagram", "--out", str(tmp_path / "b.png")]) == 0
    assert "dq_C_i/dt" in capsys.readouterr().out  # the derived equations print as before
    assert (tmp_path / "g.png").stat().st_size > 10_000
    assert (tmp_path / "b.png").stat().st_size > 10_000


def test_speed_loop_block_diagram_has_its_signals() -> None:
    diagram = block_diagram(load_model(MODELS / "pid_speed_loop.yaml"))
    signals = {(a.tail, a.head, a.label) for a in diagram.arrows if a.variable == "signal"}
    assert ("n_tach", "tach_fb", "v_t") in signals
    assert ("v_u", "drive", "u_cmd") in signals
    assert ("n_i", "oa_i", "e(n_i)") in signals

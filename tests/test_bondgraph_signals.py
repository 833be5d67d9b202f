"""Signals in the bond graph: activated bonds, modulated sources, op-amps, initial conditions.

The checks that make "the bond graph equals the block form" a fact for Figs 8 and 9: the op-amp
PID's transfer function is the PID with filter exactly, its finite-gain version tends to it, the
whole speed loop equals the block-form loop, and the motor part's energy balance closes with the
tachogenerator drawing no power. Each check is also run on a deliberately wrong model and must
fail there.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from motor_sim.bondgraph import (
    BondGraphError,
    CausalityError,
    ElementKind,
    ModelFileError,
    OutputKind,
    OutputSpec,
    derive,
    derive_symbolic,
    load_model,
)
from motor_sim.bondgraph.general import derive_general
from motor_sim.bondgraph.transfer import S, symbolic_transfer_function, transfer_coefficients
from motor_sim.integrator import ExactStepper
from motor_sim.ode import dc_motor_ode
from motor_sim.rk4 import RungeKutta4Stepper

MODELS = Path(__file__).resolve().parents[1] / "config" / "models"
PID = MODELS / "pid_opamp.yaml"
LOOP = MODELS / "pid_speed_loop.yaml"
FIG10_KI = (100.0, 200.0, 400.0, 800.0)


def _with(model, **changes):
    """A copy of ``model`` with element fields replaced: ``R_2={"modulus": ...}``."""
    elements = dict(model.elements)
    for name, fields in changes.items():
        elements[name] = dataclasses.replace(elements[name], **fields)
    return dataclasses.replace(model, elements=elements)


def _finite_gain(model):
    """``model`` with every op-amp at its finite open-loop gain."""
    ops = [n for n, e in model.elements.items() if e.kind is ElementKind.OPAMP]
    return _with(model, **{n: {"ideal": False} for n in ops})


def _pid_difference(model) -> sp.Expr:
    """Simplified H_BG(s) - (k_p + k_i/s + k_d s/(T s + 1)) over the parameter symbols."""
    p = derive_symbolic(model).parameters
    block = p["k_p"] + p["k_i"] / S + p["k_d"] * S / (p["derivative_time_constant"] * S + 1)
    return sp.simplify(symbolic_transfer_function(model, "error", "u") - block)


def test_opamp_pid_transfer_function_is_the_pid_with_filter_exactly() -> None:
    assert _pid_difference(load_model(PID)) == 0


def test_pid_check_fails_on_a_wrong_resistor() -> None:
    model = load_model(PID)
    r_2 = model.elements["R_2"].modulus
    assert _pid_difference(_with(model, R_2={"modulus": 2 * r_2})) != 0


def _response(model, values, omegas) -> np.ndarray:
    num, den = transfer_coefficients(model, "error", "u", values)
    jw = 1j * np.asarray(omegas)
    return np.polyval(num, jw) / np.polyval(den, jw)


def test_finite_gain_opamps_tend_to_the_ideal_pid() -> None:
    """|H_G / H_ideal - 1| falls like 1/G at every frequency above the integrator corner."""
    model = load_model(PID)
    finite = _finite_gain(model)
    omegas = np.logspace(0, 5, 30)
    ideal = _response(model, {}, omegas)
    errors = []
    for gain in (1e4, 1e6, 1e8):
        h = _response(finite, {"open_loop_gain": gain}, omegas)
        errors.append(float(np.max(np.abs(h / ideal - 1.0))))
    assert errors[0] > 1e-4  # the finite gain is visible ...
    assert errors[2] < 1e-5  # ... and vanishes as G grows (about (1 + k_i/w)/G),
    assert errors[1] / errors[2] == pytest.approx(100.0, rel=0.05)  # like 1/G


def test_ideal_differentiator_without_series_resistor_is_derivative_causality() -> None:
    model = load_model(PID)
    no_rs = _with(model, R_s={"modulus": sp.Integer(0)})
    with pytest.raises(CausalityError, match="derivative causality"):
        derive(no_rs)


# -- the whole speed loop (Fig 9) against the block-form loop ------------------------------------


def _block_loop(ki: float, motor_values: dict[str, float], kp=1.0, kd=0.01, tf=1e-3):
    """Continuous closed loop, motor (hand-written ODE) + PID with filter (integral and filter
    states) + tach, input v_ref, output omega: ``(A, B, C)``."""
    m = dc_motor_ode(motor_values)
    kt = motor_values["tach_constant"]
    am, bm, cw = m.A, m.B[:, [0]], m.C[[m.output_index("omega")], :]
    n = am.shape[0]
    # PID states z_i' = e, z_d' = (e - z_d)/T; u = kp e + ki z_i + (kd/T)(e - z_d)
    a = np.zeros((n + 2, n + 2))
    b = np.zeros((n + 2, 1))
    de = -kt * cw  # e = v_ref - kt omega: its gradient in the motor states
    du_dx = (kp + kd / tf) * de
    a[:n, :n] = am + bm @ du_dx
    a[:n, n] = bm[:, 0] * ki
    a[:n, n + 1] = -bm[:, 0] * kd / tf
    a[n, :n] = de
    a[n + 1, :n] = de / tf
    a[n + 1, n + 1] = -1.0 / tf
    b[:n, 0] = bm[:, 0] * (kp + kd / tf)
    b[n, 0] = 1.0
    b[n + 1, 0] = 1.0 / tf
    c = np.zeros((1, n + 2))
    c[0, :n] = cw
    return a, b, c


def _tf_of(a, b, c) -> tuple[np.ndarray, np.ndarray]:
    import control

    sys = control.minreal(control.ss2tf(control.ss(a, b, c, 0)), tol=1e-9, verbose=False)
    num, den = np.asarray(sys.num[0][0], float), np.asarray(sys.den[0][0], float)
    return num / den[0], den / den[0]


@pytest.mark.parametrize("ki", FIG10_KI)
def test_speed_loop_equals_block_form_loop(ki: float) -> None:
    model = load_model(LOOP)
    values = {"k_i": ki}
    motor = {k: v for k, v in model.resolve_values(values).items()}
    a, b, c = _block_loop(ki, motor)
    # Transfer function v_ref -> omega: coefficients to 1e-9 relative.
    num, den = transfer_coefficients(model, "v_ref", "omega", values)
    bnum, bden = _tf_of(a, b, c)
    assert len(den) == len(bden) == 5
    np.testing.assert_allclose(den, bden, rtol=1e-9)
    np.testing.assert_allclose(num, bnum[-len(num) :], rtol=1e-9)
    # Step response at the 1 kHz sample grid, both advanced by the exact matrix exponential.
    eqs = derive(model, values)
    u = np.zeros(len(eqs.input_names))
    u[eqs.input_index("v_ref")] = 1.0
    bg = ExactStepper(eqs, 1e-3)
    from motor_sim.statespace import StateEquations

    block = ExactStepper(
        StateEquations(("x",) * a.shape[0], ("v",), ("w",), a, b, c, np.zeros((1, 1))), 1e-3
    )
    x, z = np.zeros(eqs.n_states), np.zeros(a.shape[0])
    worst = 0.0
    for _ in range(300):
        x, z = bg.step(x, u), block.step(z, np.ones(1))
        worst = max(worst, abs(eqs.outputs(x, u)[eqs.output_index("omega")] - (c @ z)[0]))
    assert worst <= 1e-12


def test_speed_loop_check_fails_on_a_wrong_model() -> None:
    model = load_model(LOOP)
    wrong = _with(model, R_i={"modulus": 2 * model.elements["R_i"].modulus})
    a, b, c = _block_loop(100.0, model.resolve_values({}))
    _, den = transfer_coefficients(wrong, "v_ref", "omega")
    assert not np.allclose(den, _tf_of(a, b, c)[1], rtol=1e-9)


# -- energy balance ------------------------------------------------------------------------------


def _power_balance(model, part, into, out_of, values=None, seed=0) -> tuple[float, float]:
    """Worst |P_in - P_R - dH/dt| of the elements ``part`` at random states and inputs, with
    power entering only through the bonds ``into`` and leaving through ``out_of`` (tail, head
    pairs): any other bond leaving the part is assumed to carry no power. Also the largest P_in."""
    sym = derive_symbolic(model)
    subs = {sym.parameters[k]: v for k, v in model.resolve_values(values).items()}
    rng = np.random.default_rng(seed)
    by_ends = {(b.tail, b.head): b for b in model.bonds}
    zero = {r.effort: 0 for r in sym.resistors}
    names = [b.name for b in model.bonds]
    powers = sp.lambdify(
        [*sym.states, *sym.inputs],
        [
            sym.closed(sym.bond_variables[n][0] * sym.bond_variables[n][1]).subs(subs).subs(zero)
            for n in names
        ],
    )
    worst = scale = 0.0
    for _ in range(5):
        x = rng.normal(size=len(sym.states)) * 1e-3
        values_at = dict(zip(names, powers(*x, *rng.normal(size=len(sym.inputs))), strict=True))

        def power(bond, values_at=values_at) -> float:
            return float(values_at[bond.name])

        p_in = sum(power(by_ends[p]) for p in into) - sum(power(by_ends[p]) for p in out_of)
        absorbed = 0.0  # dissipated by R plus stored in I and C, power into each element
        for b in model.bonds:
            el = model.elements[b.head if b.head in part else b.tail]
            if el.name in part and (el.kind is ElementKind.R or el.kind.is_storage):
                absorbed += power(b) if b.head == el.name else -power(b)
        worst = max(worst, abs(p_in - absorbed))
        scale = max(scale, abs(p_in))
    return worst, scale


MOTOR_PART = [
    "j_elec",
    "R_a",
    "L_a",
    "emf",
    "j_motor",
    "J_m",
    "B_m",
    "gear",
    "j_load",
    "J_L",
    "B_L",
    "F_c",
    "tach",
    "n_tach",
]
MOTOR_IN = [("drive", "j_elec")]
MOTOR_OUT = [("j_load", "T_L")]


def test_motor_part_energy_balance_closes_and_tach_draws_no_power() -> None:
    model = load_model(LOOP)
    sym = derive_symbolic(model)
    tach_bond = next(b.name for b in model.bonds if (b.tail, b.head) == ("j_load", "tach"))
    e, f = sym.bond_variables[tach_bond]
    assert sp.simplify(e * f) == 0  # the activated bond: zero current, so zero power
    worst, scale = _power_balance(model, MOTOR_PART, MOTOR_IN, MOTOR_OUT)
    assert scale > 1e-3 and worst <= 1e-12 * scale


def test_energy_check_fails_when_the_tach_is_loaded() -> None:
    """A tach loaded by a resistor draws power: the balance without the tach bond fails."""
    model = load_model(LOOP)
    sensed = sp.Symbol("v_load", real=True)
    loaded = _with(
        model,
        v_t={"kind": ElementKind.R, "modulus": sp.Integer(100)},
        tach_fb={"expression": sensed},
    )
    spec = OutputSpec("v_load", OutputKind.EFFORT, "n_tach")
    loaded = dataclasses.replace(loaded, signals=(*loaded.signals, spec))
    assert derive_symbolic(loaded).signals["v_load"] != 0
    worst, scale = _power_balance(loaded, MOTOR_PART, MOTOR_IN, MOTOR_OUT)
    assert worst > 1e-6 * scale


# -- causality with signals ----------------------------------------------------------------------

LOOP_MODEL = """\
name: loop
parameters:
  r: {value: 2.0, unit: ohm, description: "R", min: 0.0, min_exclusive: true, max: 10.0}
  k: {value: 0.5, unit: ohm, description: "gain", min: 0.0, max: 10.0}
elements:
  src: {type: Se, role: command, input: v}
  j: {type: "1"}
  R1: {type: R, parameter: r}
  fb: {type: MSe, expression: "EXPR"}
bonds:
  - {from: src, to: j}
  - {from: j, to: R1}
  - {from: j, to: fb}
signals:
  i: {flow: j}
outputs:
  current: {flow: j}
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.yaml"
    p.write_text(text, encoding="utf-8")
    return p


def test_linear_algebraic_loop_through_modulation_is_solved(tmp_path: Path) -> None:
    model = load_model(_write(tmp_path, LOOP_MODEL.replace("EXPR", "k * i")))
    eqs = derive(model)
    # v = r i + k i  ->  i = v / (r + k)
    assert eqs.D[0, 0] == pytest.approx(1.0 / 2.5, rel=1e-15)


def test_nonlinear_algebraic_loop_is_a_causality_error(tmp_path: Path) -> None:
    model = load_model(_write(tmp_path, LOOP_MODEL.replace("EXPR", "k * i**3")))
    with pytest.raises(CausalityError, match="algebraic loop through a nonlinear modulation") as e:
        derive_symbolic(model)
    assert e.value.elements == ("fb",)


def test_derive_refuses_nonlinear_modulation(tmp_path: Path) -> None:
    text = LOOP_MODEL.replace("EXPR", "k * v**3").replace("  R1: {type: R", "  R1: {type: I")
    model = load_model(_write(tmp_path, text))
    with pytest.raises(BondGraphError, match="derive_general"):
        derive(model)


# -- the general integrator against a tight reference --------------------------------------------

VAN_DER_POL = """\
name: van_der_pol
parameters:
  mu: {value: 1.0, unit: "1", description: "nonlinearity", min: 0.0, max: 10.0}
  one: {value: 1.0, unit: "1", description: "unit L and C", min: 0.0, min_exclusive: true, max: 2.0}
elements:
  j: {type: "1"}
  L: {type: I, parameter: one}
  C: {type: C, parameter: one}
  neg_r: {type: MSe, expression: "mu * (q**2 - 1) * i"}
bonds:
  - {from: j, to: L}
  - {from: j, to: C}
  - {from: j, to: neg_r}
signals:
  i: {flow: j}
  q: {integral_of_flow: j}
initial:
  L: {flow: 0.5}
outputs:
  current: {flow: j}
"""


def test_rk4_is_fourth_order_against_a_tight_reference(tmp_path: Path) -> None:
    from scipy.integrate import solve_ivp

    model = load_model(_write(tmp_path, VAN_DER_POL))
    eqs = derive_general(model)
    x0 = eqs.initial_state
    initial = dict(zip(eqs.state_names, x0.tolist(), strict=True))
    assert initial == {"q": 0.0, "p_L": 0.5, "q_C": 0.0}  # p_L = L i(0)
    ref = solve_ivp(
        lambda t, x: eqs.derivative(x, np.zeros(0)), (0, 2.0), x0, "DOP853", rtol=1e-13, atol=1e-13
    ).y[:, -1]
    errors = []
    for substeps in (10, 20):
        stepper = RungeKutta4Stepper(eqs, 0.1, substeps)
        x = x0
        for _ in range(20):
            x = stepper.step(x, np.zeros(0))
        errors.append(np.max(np.abs(x - ref)))
    assert errors[1] < 1e-8
    assert errors[0] / errors[1] == pytest.approx(16.0, rel=0.15)


# -- model-file errors of the new elements -------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "key", "message"),
    [
        (
            '  neg_r: {type: MSe, expression: "mu * (q**2 - 1) * i"}',
            '  neg_r: {type: MSe, expression: "mu * z"}',
            "elements.neg_r.expression",
            "undefined name(s) 'z'",
        ),
        ("  L: {flow: 0.5}", "  j: {flow: 0.5}", "initial.j", "not a declared I or C"),
        ("  L: {flow: 0.5}", "  C: {flow: 0.5}", "initial.C.flow", "unknown key 'flow'"),
        ("  i: {flow: j}", "  i: {effort: j}", "signals.i.effort", "a 1-junction has no single"),
    ],
)
def test_bad_signal_elements_name_file_key_and_line(tmp_path, old, new, key, message) -> None:
    path = _write(tmp_path, VAN_DER_POL.replace(old, new))
    with pytest.raises(ModelFileError) as err:
        load_model(path)
    assert err.value.key == key
    assert message in str(err.value)
    assert err.value.line == VAN_DER_POL.replace(old, new).splitlines().index(new) + 1
    assert str(err.value).startswith(f"{path}:{err.value.line}: {key}:")


def test_effort_sensor_on_a_one_junction_is_rejected(tmp_path: Path) -> None:
    text = VAN_DER_POL.replace("  neg_r: {type: MSe", "  d: {type: De}\n  neg_r: {type: MSe")
    text = text.replace(
        "  - {from: j, to: neg_r}", "  - {from: j, to: neg_r}\n  - {from: j, to: d}"
    )
    with pytest.raises(ModelFileError, match="must be bonded to a 0-junction") as err:
        load_model(_write(tmp_path, text))
    assert err.value.key == "elements.d"


def test_opamp_sensing_an_unknown_node_is_rejected(tmp_path: Path) -> None:
    text = PID.read_text(encoding="utf-8").replace("minus: n_p,", "minus: n_q,")
    with pytest.raises(ModelFileError, match="'n_q' is not a declared element") as err:
        load_model(_write(tmp_path, text))
    assert err.value.key == "elements.oa_p.minus"

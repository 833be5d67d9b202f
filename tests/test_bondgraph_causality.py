"""Causality assignment (SCAP) of the shipped models and rejection of inconsistent ones."""

from __future__ import annotations

from pathlib import Path

import pytest

from motor_sim.bondgraph import CausalityError, assign_causality, load_model

MODELS = Path(__file__).resolve().parents[1] / "config" / "models"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "model.yaml"
    path.write_text(text, encoding="utf-8")
    return path


PARAM = """
parameters:
  k: {value: 1.0, unit: "1", description: "gain", min: 0.0, min_exclusive: true, max: 10.0}
"""


def test_dc_motor_strokes_and_reflection() -> None:
    model = load_model(MODELS / "dc_motor.yaml")
    c = assign_causality(model)
    bonds = {(b.tail, b.head): b.name for b in model.bonds}
    expected_stroke = {
        ("V_a", "j_elec"): "j_elec",  # Se imposes effort on the junction
        ("j_elec", "R_a"): "j_elec",  # R in resistance causality
        ("j_elec", "L_a"): "L_a",  # I integral: receives effort, returns current
        ("j_elec", "emf"): "j_elec",
        ("emf", "j_motor"): "j_motor",
        ("j_motor", "J_m"): "J_m",  # J_m integral
        ("j_motor", "B_m"): "j_motor",
        ("j_motor", "gear"): "j_motor",
        ("gear", "j_load"): "gear",  # the gear imposes the load-side flow
        ("j_load", "J_L"): "j_load",  # J_L derivative: effort comes out of it
        ("j_load", "B_L"): "j_load",
        ("j_load", "F_c"): "j_load",  # Coulomb R in resistance causality
        ("j_load", "T_L"): "j_load",
        ("j_load", "tach"): "j_load",
        ("tach", "tach_port"): "tach_port",  # Sf receives the tach voltage
    }
    got = {ends: c.stroke_end[name] for ends, name in bonds.items()}
    assert got == expected_stroke
    assert c.integral_storages() == ("L_a", "J_m")
    assert c.derivative_storages() == ("J_L",)
    assert c.storage["J_L"].reflected_into == "J_m"
    assert c.storage["J_m"].reflected_into is None
    assert c.resistance_causality("F_c")
    assert c.effort_imposer(bonds[("V_a", "j_elec")]) == "V_a"


def test_inertia_all_integral() -> None:
    model = load_model(MODELS / "inertia.yaml")
    c = assign_causality(model)
    assert c.integral_storages() == ("J",)
    assert c.derivative_storages() == ()
    strokes = {b.head: c.stroke_end[b.name] for b in model.bonds}
    assert strokes == {"j": "j", "J": "J", "b": "j", "F_c": "j", "T_L": "j"}


def test_two_effort_sources_on_a_zero_junction_rejected() -> None:
    model = load_model(MODELS / "conflict_two_sources.yaml")
    with pytest.raises(CausalityError) as info:
        assign_causality(model)
    msg = str(info.value)
    assert "0-junction 'j0'" in msg
    assert "'Se1'" in msg and "'Se2'" in msg
    assert {"Se1", "Se2"} <= set(info.value.elements)


def test_two_flow_sources_on_a_one_junction_rejected(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        "name: two_sf\n"
        + PARAM
        + """
elements:
  Sf1: {type: Sf, role: command}
  Sf2: {type: Sf, role: fixed}
  j1: {type: "1"}
  R1: {type: R, parameter: k}
bonds:
  - {from: Sf1, to: j1}
  - {from: Sf2, to: j1}
  - {from: j1, to: R1}
outputs:
  w: {flow: j1}
""",
    )
    with pytest.raises(CausalityError, match="flow sources 'Sf1' and 'Sf2'") as info:
        assign_causality(load_model(path))
    assert {"Sf1", "Sf2"} <= set(info.value.elements)


def test_derivative_storage_without_rigid_partner_rejected(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        "name: driven_inertia\n"
        + PARAM
        + """
elements:
  Sf1: {type: Sf, role: command}
  j1: {type: "1"}
  M: {type: I, parameter: k}
bonds:
  - {from: Sf1, to: j1}
  - {from: j1, to: M}
outputs:
  w: {flow: j1}
""",
    )
    with pytest.raises(CausalityError, match="'M' is in derivative causality") as info:
        assign_causality(load_model(path))
    assert info.value.elements == ("M",)


def test_nonlinear_r_in_conductance_causality_rejected(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        "name: coulomb_on_source\n"
        + PARAM
        + """
elements:
  Se1: {type: Se, role: command}
  j0: {type: "0"}
  F: {type: R, law: coulomb, parameter: k}
  C1: {type: C, parameter: k}
bonds:
  - {from: Se1, to: j0}
  - {from: j0, to: F}
  - {from: j0, to: C1}
outputs:
  v: {effort: j0}
""",
    )
    with pytest.raises(CausalityError, match="nonlinear R 'F'") as info:
        assign_causality(load_model(path))
    assert "F" in info.value.elements

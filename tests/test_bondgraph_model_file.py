"""Model file loading: the shipped models, parameter specs and located errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from motor_sim.bondgraph import (
    BondGraphError,
    ElementKind,
    ModelFileError,
    ParameterSpec,
    SourceRole,
    load_model,
)

MODELS = Path(__file__).resolve().parents[1] / "config" / "models"

GOOD = """\
name: tiny
parameters:
  r: {value: 2.0, unit: ohm, description: "resistance", min: 0.0, min_exclusive: true, max: 9.0}
  l: {value: 1.0, unit: H, description: "inductance", min: 0.0, min_exclusive: true, max: 9.0}
elements:
  V: {type: Se, role: command, input: voltage}
  j: {type: "1"}
  R1: {type: R, parameter: r}
  L1: {type: I, parameter: l}
bonds:
  - {from: V, to: j}
  - {from: j, to: R1}
  - {from: j, to: L1}
outputs:
  i: {flow: j, unit: A}
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "m.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _error(tmp_path: Path, text: str) -> ModelFileError:
    path = _write(tmp_path, text)
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    err = info.value
    assert err.path == str(path)
    assert str(err).startswith(f"{path}:{err.line}: ")
    return err


@pytest.mark.parametrize("stem", sorted(p.stem for p in MODELS.glob("*.yaml")))
def test_every_model_keeps_the_name_its_file_gives(stem: str) -> None:
    """The ``name:`` of the file, also for models with signal inputs (a loop over the inputs
    once took the last input's name for the model's: 'accel_d' for the ARSMC of Fig 16)."""
    import yaml

    declared = yaml.safe_load((MODELS / f"{stem}.yaml").read_text())["name"]
    assert load_model(MODELS / f"{stem}.yaml").name == declared


def test_dc_motor_parameters() -> None:
    model = load_model(MODELS / "dc_motor.yaml")
    assert model.name == "dc_motor"
    assert model.path.endswith("dc_motor.yaml")
    expected = {
        "armature_resistance": (3.13, True),
        "armature_inductance": (0.333e-3, True),
        "torque_constant": (16.8e-3, True),
        "rotor_inertia": (13.2e-7, True),
        "rotor_viscous_friction": (2.132465e-6, False),
        "gear_ratio": (81.0, True),
        "gear_efficiency": (1.0, True),
        "load_inertia": (0.0, False),
        "load_viscous_friction": (0.0, False),
        "load_coulomb_friction": (0.0, False),
        "tach_constant": (1.0, True),
    }
    assert {n: (p.default, p.minimum_exclusive) for n, p in model.parameters.items()} == expected
    assert all(isinstance(p, ParameterSpec) and p.minimum == 0.0 for p in model.parameters.values())
    assert model.parameters["gear_efficiency"].maximum == 1.0
    assert model.defaults()["gear_ratio"] == 81.0
    roles = {e.input_name: e.role for e in model.sources()}
    assert roles == {
        "voltage": SourceRole.COMMAND,
        "load_torque": SourceRole.LOAD_TORQUE,
        "tach_current": SourceRole.FIXED,
    }
    assert model.elements["gear"].kind is ElementKind.TF
    assert str(model.elements["gear"].efficiency) == "gear_efficiency"
    assert [o.name for o in model.outputs] == [
        "theta",
        "omega",
        "current",
        "tach_voltage",
        "torque",
    ]


def test_inertia_parameters() -> None:
    model = load_model(MODELS / "inertia.yaml")
    assert model.defaults() == {"inertia": 1.0, "viscous_friction": 0.5, "coulomb_friction": 1.5}
    assert model.parameters["inertia"].minimum_exclusive
    assert not model.parameters["coulomb_friction"].minimum_exclusive


def test_good_file_loads(tmp_path: Path) -> None:
    model = load_model(_write(tmp_path, GOOD))
    assert [b.name for b in model.bonds] == ["b1", "b2", "b3"]
    assert model.bonds[1].tail == "j" and model.bonds[1].head == "R1"


def test_unknown_element_type(tmp_path: Path) -> None:
    err = _error(tmp_path, GOOD.replace("type: R,", "type: RR,"))
    assert err.key == "elements.R1.type"
    assert err.line == 8
    expected = "Se, Sf, R, C, I, TF, MTF, GY, MGY, MSe, MSf, OpAmp, De, Df, 0, 1"
    assert f"unknown element type 'RR' (expected one of {expected})" in str(err)


def test_dangling_bond(tmp_path: Path) -> None:
    err = _error(tmp_path, GOOD.replace("{from: j, to: L1}", "{from: j, to: L2}"))
    assert err.key == "bonds[2].to"
    assert err.line == 13
    assert "'L2' is not a declared element" in str(err)


def test_undefined_parameter(tmp_path: Path) -> None:
    err = _error(tmp_path, GOOD.replace("parameter: l}", "parameter: 2 * inductance}"))
    assert err.key == "elements.L1.parameter"
    assert err.line == 9
    assert "'inductance'" in str(err)


def test_bad_yaml(tmp_path: Path) -> None:
    err = _error(tmp_path, GOOD.replace('  j: {type: "1"}', '  j: {type: "1"'))
    assert err.line is not None and 6 <= err.line <= 8
    assert "invalid YAML" in str(err)


def test_unknown_key(tmp_path: Path) -> None:
    err = _error(tmp_path, GOOD.replace("parameter: r}", "parameter: r, colour: red}"))
    assert err.key == "elements.R1.colour"
    assert err.line == 8
    assert "unknown key 'colour'" in str(err)


def test_missing_key(tmp_path: Path) -> None:
    err = _error(tmp_path, GOOD.replace("role: command, ", ""))
    assert err.key == "elements.V.role"
    assert "missing required key" in str(err)


def test_wrong_type(tmp_path: Path) -> None:
    err = _error(tmp_path, GOOD.replace("value: 2.0", "value: two"))
    assert err.key == "parameters.r.value"
    assert err.line == 3
    assert "expected a number" in str(err)


def test_default_out_of_range(tmp_path: Path) -> None:
    err = _error(tmp_path, GOOD.replace("value: 2.0", "value: 0.0"))
    assert err.key == "parameters.r.value"
    assert "outside the range (0, 9]" in str(err)


def test_wrong_port_count(tmp_path: Path) -> None:
    err = _error(tmp_path, GOOD.replace("  - {from: j, to: R1}\n", ""))
    assert err.key == "elements.R1"
    assert "needs 1 bond(s), has 0" in str(err)


def test_missing_file_is_a_bond_graph_error(tmp_path: Path) -> None:
    with pytest.raises(BondGraphError, match="cannot read model file"):
        load_model(tmp_path / "absent.yaml")

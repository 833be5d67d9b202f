"""Picture and text report of the models."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from motor_sim.bondgraph import derive_symbolic, describe, load_model, render_png

MODELS = Path(__file__).resolve().parents[1] / "config" / "models"


@pytest.mark.parametrize("name", ["dc_motor", "inertia", "conflict_two_sources"])
def test_render_png(tmp_path: Path, name: str) -> None:
    out = tmp_path / f"{name}.png"
    render_png(load_model(MODELS / f"{name}.yaml"), out)
    assert out.stat().st_size > 15_000
    img = mpimg.imread(out)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 600
    ink = np.count_nonzero(img[..., :3].min(axis=2) < 0.8)
    assert ink > 3000


def test_render_marks_derivative_causality(tmp_path: Path) -> None:
    out = tmp_path / "m.png"
    render_png(load_model(MODELS / "dc_motor.yaml"), out)
    img = mpimg.imread(out)[..., :3]
    red = (img[..., 0] > 0.6) & (img[..., 1] < 0.35) & (img[..., 2] < 0.35)
    assert np.count_nonzero(red) > 100  # the reflected J_L is drawn in red


@pytest.mark.parametrize("name", ["dc_motor", "inertia"])
def test_describe_mentions_states_equations_outputs(name: str) -> None:
    model = load_model(MODELS / name.__add__(".yaml"))
    text = describe(model)
    sym = derive_symbolic(model)
    for x in sym.states:
        assert f"d{x}/dt = " in text
    for u in sym.inputs:
        assert str(u) in text
    for out in sym.outputs:
        assert f"  {out} = " in text
    for element in model.elements:
        assert element in text
    for bond in model.bonds:
        assert f"{bond.name} " in text


def test_describe_dc_motor_reflection() -> None:
    text = describe(load_model(MODELS / "dc_motor.yaml"))
    assert "J_L: derivative, reflected into 'J_m'" in text
    assert "e_F_c = load_coulomb_friction*sign(flow)" in text

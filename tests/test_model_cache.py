"""Derived models come from the disk cache while the model file and code are unchanged, and are
derived again when either changes."""

from __future__ import annotations

import importlib
import shutil
from pathlib import Path

import numpy as np
import pytest

from motor_sim import model_cache, models

INERTIA = Path(__file__).resolve().parents[1] / "config" / "models" / "inertia.yaml"


@pytest.fixture
def model(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv(model_cache.CACHE_ENV, str(tmp_path / "cache"))
    path = tmp_path / "inertia.yaml"
    shutil.copy(INERTIA, path)
    return path


def _fresh(path: Path):
    """Equations and summary with the in-memory caches emptied: only the disk cache is left."""
    models._equations.cache_clear()
    models._load.cache_clear()
    summary = models.summary(path)
    return models.equations(path, summary.defaults()), summary


def _derivations(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Count calls of the bond graph loader (what a cache hit skips)."""
    import motor_sim.bondgraph as bondgraph

    calls: list[str] = []
    real = bondgraph.load_model

    def counting(path):
        calls.append(str(path))
        return real(path)

    monkeypatch.setattr(bondgraph, "load_model", counting)
    return calls


def test_unchanged_model_is_read_from_the_cache(model: Path, monkeypatch) -> None:
    first, _ = _fresh(model)
    assert sorted(p.name.split("-")[0] for p in (model.parent / "cache").iterdir()) == [
        "equations",
        "summary",
        "symbolic",
    ]
    calls = _derivations(monkeypatch)
    again, _ = _fresh(model)
    assert calls == []
    np.testing.assert_array_equal(again.A, first.A)
    assert again.nonlinear[0].coulomb_level == first.nonlinear[0].coulomb_level == 1.5
    assert float(again.nonlinear[0].law(np.array(-2.0))) == -1.5


def test_editing_the_model_file_invalidates_the_cache(model: Path, monkeypatch) -> None:
    before, summary = _fresh(model)
    assert summary.defaults()["viscous_friction"] == 0.5
    text = model.read_text()
    model.write_text(text.replace("{value: 0.5, unit: N m s/rad", "{value: 0.9, unit: N m s/rad"))
    calls = _derivations(monkeypatch)
    after, summary = _fresh(model)
    assert calls, "the edited model file was not derived again"
    assert summary.defaults()["viscous_friction"] == 0.9
    w = before.state_names.index(next(n for n in before.state_names if "theta" not in n))
    assert before.A[w, w] == pytest.approx(-0.5) and after.A[w, w] == pytest.approx(-0.9)


def test_a_change_of_the_deriving_code_invalidates_the_cache(model: Path, monkeypatch) -> None:
    _fresh(model)
    monkeypatch.setattr(model_cache, "code_version", lambda: "another version of the code")
    calls = _derivations(monkeypatch)
    _fresh(model)
    assert calls


def test_cache_off_stores_nothing(model: Path, monkeypatch) -> None:
    monkeypatch.setenv(model_cache.CACHE_ENV, "off")
    _fresh(model)
    assert not (model.parent / "cache").exists()


def _symbolic_derivations(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Count the sympy derivations behind derive_symbolic (what a cache hit skips)."""
    derive = importlib.import_module(
        "motor_sim.bondgraph.derive"
    )  # the package's derive: a function
    calls: list[str] = []
    real = derive._derive_symbolic

    def counting(model):
        calls.append(model.name)
        return real(model)

    monkeypatch.setattr(derive, "_derive_symbolic", counting)
    derive.derive_symbolic.cache_clear()
    return calls


def test_symbolic_equations_come_from_the_cache_until_the_model_changes(
    tmp_path: Path, monkeypatch
) -> None:
    """A bond-graph controller's symbolic equations: derived once, then read from the disk
    (equal to the derivation), derived again once the model file's content changes."""
    from motor_sim.bondgraph import load_model

    derive = importlib.import_module("motor_sim.bondgraph.derive")
    monkeypatch.setenv(model_cache.CACHE_ENV, str(tmp_path / "cache"))
    path = tmp_path / "arsmc_controller.yaml"
    shutil.copy(INERTIA.parent / "arsmc_controller.yaml", path)
    calls = _symbolic_derivations(monkeypatch)
    first = derive.derive_symbolic(load_model(path))
    assert calls == ["arsmc_controller"]
    derive.derive_symbolic.cache_clear()
    again = derive.derive_symbolic(load_model(path))
    assert calls == ["arsmc_controller"], "derived again although the model did not change"
    assert again.states == first.states and again.inputs == first.inputs
    assert [str(e) for e in again.rhs] == [str(e) for e in first.rhs]
    text = path.read_text()
    edited = text.replace("k_s: {value: 50.0,", "k_s: {value: 40.0,", 1)
    assert edited != text
    path.write_text(edited)
    derive.derive_symbolic.cache_clear()
    derive.derive_symbolic(load_model(path))
    assert calls == ["arsmc_controller", "arsmc_controller"], "a changed model was not derived"


_PROGRAM_RUN = """
import json, sys
from controllers.base import Measurement, Reference
from controllers.registry import make_law
gains = json.loads(sys.argv[1])
law = make_law("bond_graph", gains)
commands = [law.update(k * 1e-4, Measurement(0.2 - 1e-3 * k, 0.1), Reference(0.0, 1.0, 0.0))
            for k in range(50)]
print(json.dumps({"sympy": "sympy" in sys.modules, "commands": commands}))
"""


def test_a_bond_graph_controller_starts_from_the_cache_without_sympy(tmp_path: Path) -> None:
    """A bond-graph controller's compiled program: derived (sympy) by the first process, read
    from the disk by the next one without importing sympy and giving the same commands, and
    derived again once the model file changes (other gains, other commands)."""
    import json
    import os
    import subprocess
    import sys

    path = tmp_path / "arsmc_controller.yaml"
    shutil.copy(INERTIA.parent / "arsmc_controller.yaml", path)
    gains = {
        "model_file": str(path),
        "inputs": "theta = theta; omega = omega; theta_d = theta_d; omega_d = omega_d; "
        "accel_d = accel_d",
        "command": "u_unsat",
        "discretization": "euler",
        "state_limits": "p_I_J = inertia_min / gamma, inertia_max / gamma",
        "feedback": "state",
    }
    env = {**os.environ, model_cache.CACHE_ENV: str(tmp_path / "cache")}

    def run() -> dict:
        done = subprocess.run(
            [sys.executable, "-c", _PROGRAM_RUN, json.dumps(gains)],
            env=env, capture_output=True, text=True, check=True, timeout=120,
        )  # fmt: skip
        return json.loads(done.stdout)

    first, second = run(), run()
    assert first["sympy"] and not second["sympy"]
    assert second["commands"] == first["commands"]
    assert len(list((tmp_path / "cache").glob("controller-*.pkl"))) == 1
    text = path.read_text()
    path.write_text(text.replace("k_s: {value: 50.0,", "k_s: {value: 40.0,", 1))
    third = run()
    assert third["sympy"] and third["commands"] != first["commands"]


def test_compiled_functions_pickle_as_their_source_and_compute_the_same() -> None:
    """motor_sim.compiled: a lambdified expression with math functions, sign and Heaviside
    pickles (as its source) and computes what sympy's own lambdify does, bit for bit."""
    import pickle

    import sympy as sp

    from motor_sim.compiled import MODULES, Chain, lambdify

    x, y = sp.symbols("x y", real=True)
    expr = [sp.sqrt(x**2 + 1) * sp.sign(y) + sp.Heaviside(x - y), sp.exp(-x) * sp.atan2(y, x)]
    reference = sp.lambdify([x, y], expr, list(MODULES))
    compiled = pickle.loads(pickle.dumps(lambdify([x, y], expr)))
    chain = pickle.loads(pickle.dumps(Chain([], lambdify([x, y], expr))))
    for a, b in [(0.3, -2.0), (-1.5, 0.0), (2.0, 2.0), (0.0, 1e-300)]:
        assert compiled(a, b) == reference(a, b) == chain(a, b)

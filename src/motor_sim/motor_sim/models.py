"""Model files to state equations: the bond graph (primary) or the hand-written ODE (check).

Derived equations and the parameter table of a model file come from :mod:`motor_sim.model_cache`
when the file (and the deriving code) are unchanged, so a run need not import sympy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from motor_sim import model_cache
from motor_sim.ode import dc_motor_ode, inertia_ode
from motor_sim.plant import PlantError
from motor_sim.statespace import CoulombLaw, StateEquations

if TYPE_CHECKING:
    from motor_sim.bondgraph import BondGraphModel

ODE_BY_MODEL: dict[str, Callable[[Mapping[str, float]], StateEquations]] = {
    "dc_motor": dc_motor_ode,
    "inertia": inertia_ode,
}


@lru_cache(maxsize=16)
def _load(path: str, mtime_ns: int) -> BondGraphModel:
    from motor_sim.bondgraph import load_model

    return load_model(path)


@dataclass(frozen=True)
class ParameterInfo:
    """A model parameter's default, unit and range (the fields of the bond graph's spec)."""

    name: str
    default: float
    unit: str
    description: str
    minimum: float
    maximum: float
    minimum_exclusive: bool = False


@dataclass(frozen=True)
class ModelSummary:
    """A model file's name and parameter table: what validating an experiment needs."""

    name: str
    parameters: Mapping[str, Any]

    def defaults(self) -> dict[str, float]:
        """Default value of every parameter, by name."""
        return {name: spec.default for name, spec in self.parameters.items()}


def summary(path: str | Path) -> ModelSummary:
    """The name and parameters of the model in ``path`` (cached on disk by its content)."""
    p = Path(path)
    try:
        digest = model_cache.file_digest(p)
    except OSError as err:
        raise PlantError(f"model_file: cannot read {p} ({err.strerror})") from err

    def read() -> ModelSummary:
        model = load(p)
        return ModelSummary(
            model.name,
            {
                name: ParameterInfo(
                    s.name,
                    s.default,
                    s.unit,
                    s.description,
                    s.minimum,
                    s.maximum,
                    s.minimum_exclusive,
                )
                for name, s in model.parameters.items()
            },
        )

    return model_cache.cached("summary", model_cache.key(digest), read)


def load(path: str | Path) -> BondGraphModel:
    """The bond graph model in ``path`` (cached while the file is unchanged)."""
    p = Path(path)
    try:
        mtime = p.stat().st_mtime_ns
    except OSError as err:
        raise PlantError(f"model_file: cannot read {p} ({err.strerror})") from err
    return _load(str(p.resolve()), mtime)


def check_value(spec: Any, value: Any, label: str) -> float:
    """``value`` as a float within the parameter's range, else a PlantError naming ``label``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise PlantError(f"{label}: expected a finite number ({spec.unit}), got {value!r}")
    value = float(value)
    low = spec.minimum
    too_low = low is not None and (value <= low if spec.minimum_exclusive else value < low)
    too_high = spec.maximum is not None and value > spec.maximum
    if too_low or too_high:
        bracket = "(" if spec.minimum_exclusive else "["
        raise PlantError(
            f"{label}: {value!r} {spec.unit} is outside {bracket}{low}, {spec.maximum}]"
        )
    return value


def resolve_values(
    model: BondGraphModel | ModelSummary, overrides: Mapping[str, Any], prefix: str = ""
) -> dict[str, float]:
    """The model's defaults with ``overrides`` applied, each checked against its range."""
    values = model.defaults()
    for name, value in overrides.items():
        spec = model.parameters.get(name)
        if spec is None:
            raise PlantError(
                f"{prefix}{name}: model '{model.name}' has no such parameter "
                f"(known: {sorted(model.parameters)})"
            )
        values[name] = check_value(spec, value, prefix + name)
    return values


def equations(
    path: str | Path, values: Mapping[str, float], kind: str = "bond_graph"
) -> StateEquations:
    """State equations of the model in ``path`` for ``values``: ``bond_graph`` or ``ode``.

    Cached per model file (and its modification time), values and kind: a sweep or a parameter
    rebuild derives each set once.
    """
    p = Path(path)
    try:
        mtime = p.stat().st_mtime_ns
    except OSError as err:
        raise PlantError(f"model_file: cannot read {p} ({err.strerror})") from err
    return _equations(str(p.resolve()), mtime, tuple(sorted(values.items())), kind)


@lru_cache(maxsize=256)
def _equations(path: str, mtime_ns: int, values: tuple, kind: str) -> StateEquations:
    if kind not in ("bond_graph", "ode"):
        raise PlantError(f"plant_equations: {kind!r} is not one of ['bond_graph', 'ode']")
    name = model_cache.key(model_cache.file_digest(path), values, kind)
    eqs = model_cache.cached(
        "equations", name, lambda: _portable(_derive(path, mtime_ns, values, kind))
    )
    return _frozen(eqs)


def _portable(eqs: StateEquations) -> StateEquations:
    """The same equations with Coulomb laws as :class:`CoulombLaw`, which unpickle without
    importing the bond graph code (and sympy)."""
    resistors = tuple(
        r if r.coulomb_level is None else replace(r, law=CoulombLaw(float(r.coulomb_level)))
        for r in eqs.nonlinear
    )
    return replace(eqs, nonlinear=resistors)


def _derive(path: str, mtime_ns: int, values: tuple, kind: str) -> StateEquations:
    values = dict(values)
    model = _load(path, mtime_ns)
    if kind == "bond_graph":
        from motor_sim.bondgraph import derive

        return derive(model, values)
    if kind == "ode":
        ode = ODE_BY_MODEL.get(model.name)
        if ode is None:
            raise PlantError(
                f"plant_equations: no hand-written ODE for model '{model.name}' "
                f"(available: {sorted(ODE_BY_MODEL)})"
            )
        return ode(values)


def _frozen(eqs: StateEquations) -> StateEquations:
    """Make the cached matrices read-only: the cache hands the same arrays to every plant."""
    arrays = [eqs.A, eqs.B, eqs.C, eqs.D, eqs.output_nonlinear_gain]  # also after unpickling
    for r in eqs.nonlinear:
        arrays += [r.flow_state, r.flow_input, r.effort_gain]
    for a in arrays:
        if a is not None:
            a.setflags(write=False)
    return eqs

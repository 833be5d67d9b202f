"""A chunk's sets set up at once: values checked and the batch plan built from arrays.

The per-set path (:func:`servo_sim.study.sets.set_experiment`, then
:func:`servo_sim.sim.batch.plan_batch`) validates every set through the plant settings table,
derives its equations and writes a model-cache entry, solves its initial state and validates its
gains: ~4 ms a set, more than stepping it. Here each of those is one array operation over the
chunk with the same arithmetic per set, so a set's numbers are the per-set path's
(``tests/test_study_fast.py`` compares both bit for bit). A set that fails a check gets its
error message from the per-set path itself; anything this module does not cover (hand-written
ODE plants, static nonlinear laws, a model-defined initial state, a singular initial state)
makes :func:`prepare` return None and the chunk takes the per-set path. A set whose Coulomb
friction is above zero is not the batch's (:mod:`servo_sim.study.engines`): it is left out of
the plan and listed in ``scalar``, for the scalar loop.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.base import GainError
from controllers.motor_design import MotorParameterError, voltage_referred_model
from controllers.registry import gain_values, law_kind
from motor_sim import models
from motor_sim.equation_stack import equation_stack
from motor_sim.plant import INITIAL_QUANTITIES, PlantError
from motor_sim.plant_settings import MODEL_PREFIX, SETTINGS_BY_NAME
from servo_sim.experiment import Experiment
from servo_sim.sim.batch import BatchPlan, _check
from servo_sim.study.sets import set_experiment
from servo_sim.study.spec import Parameter

#: What the per-set path raises for an invalid set (its message is the set's error).
SET_ERRORS = (GainError, PlantError, ValueError, TypeError)


@dataclass
class PreparedChunk:
    """The chunk's valid batch sets as one :class:`BatchPlan` (``valid``: their indices, in
    plan order), each set's error (None when valid), the run.json parts each planned set's
    metrics read (``run_infos``, in plan order) and the valid sets the batch cannot run
    (``scalar``: Coulomb friction above zero)."""

    plan: BatchPlan | None
    valid: list[int]
    errors: list[str | None]
    run_infos: list[dict[str, Any]]
    scalar: list[int] = field(default_factory=list)


def _in_range(values: np.ndarray, low, high, exclusive: bool) -> np.ndarray:
    """``models.check_value`` / ``Setting.check`` on an array: finite and within the range."""
    ok = np.isfinite(values)
    if low is not None:
        ok &= values > low if exclusive else values >= low
    if high is not None:
        ok &= values <= high
    return ok


def _by_kind(params: Sequence[Parameter], values: Mapping[str, np.ndarray]):
    out: dict[str, dict[str, np.ndarray]] = {"model": {}, "plant": {}, "gains": {}}
    for p in params:
        out[p.kind][p.name] = np.asarray(values[p.key], dtype=float)
    return out


def prepare(
    base: Experiment, params: Sequence[Parameter], values: Mapping[str, np.ndarray]
) -> PreparedChunk | None:
    """The chunk's plan, errors and run infos; None when the per-set path must run it."""
    n = len(next(iter(values.values())))
    kind = _check([base])
    varied = _by_kind(params, values)
    settings = base.plant_settings
    summary = models.summary(settings.model_file)
    ok = np.ones(n, dtype=bool)
    for name, arr in varied["model"].items():
        spec = summary.parameters[name]
        ok &= _in_range(arr, spec.minimum, spec.maximum, spec.minimum_exclusive)
    for name, arr in varied["plant"].items():
        s = SETTINGS_BY_NAME[name]
        ok &= _in_range(arr, s.minimum, s.maximum, s.minimum_exclusive)
    spec0 = base.controllers[0]
    gains_cls = law_kind(spec0.kind)[1]
    base_gains = gain_values(spec0.gains)
    gains: list[Any] = [None] * n
    shared = None if varied["gains"] else gains_cls.from_mapping(base_gains)
    for j in range(n):
        if not ok[j]:
            continue
        if shared is not None:
            gains[j] = shared
            continue
        changed = gain_values({k: float(a[j]) for k, a in varied["gains"].items()})
        try:
            g = gains_cls(**{**base_gains, **changed})
            g.validate()
        except GainError:
            ok[j] = False
            continue
        gains[j] = g
    errors: list[str | None] = [None] * n
    for j in np.flatnonzero(~ok):
        try:
            set_experiment(base, params, {k: float(v[j]) for k, v in values.items()})
        except SET_ERRORS as err:
            errors[j] = str(err)
            continue
        return None  # a check here is stricter than the per-set path's: let that path run it
    valid = [int(j) for j in np.flatnonzero(ok)]
    if not valid:
        return PreparedChunk(None, [], errors, [])
    m = len(valid)
    model = {k: v[valid] for k, v in varied["model"].items()}
    plant = {k: v[valid] for k, v in varied["plant"].items()}
    model_values = {**{k: float(v) for k, v in settings.model_values.items()}, **model}
    stack = equation_stack(
        settings.model_file, settings.plant_equations, model_values, m, settings.model_values
    )
    if stack is None or stack.eqs.initial_state is not None:
        return None
    # As plan_batch's check: a Coulomb level above zero is not the batch's (stick/slip).
    friction = np.any(stack.coulomb_levels > 0.0, axis=1)
    scalar = [valid[b] for b in np.flatnonzero(friction)]
    mats = stack.matrices
    if scalar:
        keep = ~friction
        valid = [valid[b] for b in np.flatnonzero(keep)]
        if not valid:
            return PreparedChunk(None, [], errors, [], scalar)
        m = len(valid)
        mats = {k: v[keep] for k, v in mats.items()}
        model = {k: v[keep] for k, v in model.items()}
        plant = {k: v[keep] for k, v in plant.items()}
        model_values = {**model_values, **model}
    eqs = stack.eqs
    setting = {
        k: np.broadcast_to(np.asarray(plant.get(k, settings.values[k]), dtype=float), (m,))
        for k in ("voltage_max", "initial_position", "initial_velocity", "initial_current")
    }
    if "current" not in eqs.output_names and np.any(setting["initial_current"] != 0.0):
        return None
    initial = {"theta": setting["initial_position"], "omega": setting["initial_velocity"]}
    if "current" in eqs.output_names:
        initial["current"] = setting["initial_current"]
    x0 = _initial_states(eqs, mats["C"], initial, m)
    if x0 is None:
        return None
    vmax = (
        np.array(setting["voltage_max"], dtype=float)
        if settings.saturation_enabled
        else np.full(m, math.inf)
    )
    plan = BatchPlan(
        template=base, kind=kind, eqs=eqs, A=mats["A"], B=mats["B"], G=mats["G"],
        C=mats["C"], D=mats["D"], x0=x0, vmax=vmax, gains=[gains[j] for j in valid],
    )  # fmt: skip
    infos = _run_infos(base, params, values, valid, model_values, model)
    return PreparedChunk(plan, valid, errors, infos, scalar)


def _initial_states(eqs, C: np.ndarray, initial: Mapping[str, np.ndarray], m: int):
    """``motor_sim.plant.initial_state`` of every set (None where it would raise)."""
    names = [q for q in INITIAL_QUANTITIES if q in eqs.output_names]
    Cs = C[:, [eqs.output_index(q) for q in names]]
    y = np.stack([np.asarray(initial.get(q, np.zeros(m)), dtype=float) for q in names], axis=1)
    if Cs.shape[1] != Cs.shape[2]:
        if y.any():
            return None
        return np.zeros((m, eqs.n_states))
    try:
        return np.linalg.solve(Cs, y[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return None


def _run_infos(base, params, values, valid, model_values, model) -> list[dict[str, Any]]:
    """``servo_sim.study.sets.run_info`` of each valid set, without its Experiment."""
    spec0 = base.controllers[0]
    design = (base.raw.get("controllers") or [{}])[0].get("design") or {}
    referred = bool(design.get("voltage_referred") and model)
    infos = []
    for b, j in enumerate(valid):
        plant_params = dict(base.plant_params)
        gains = dict(spec0.gains)
        for p in params:
            value = float(values[p.key][j])
            if p.kind == "model":
                plant_params[f"{MODEL_PREFIX}{p.name}"] = value
            elif p.kind == "plant":
                plant_params[p.name] = value
            else:
                gains[p.name] = value
        mv = {k: (float(v[b]) if isinstance(v, np.ndarray) else v) for k, v in model_values.items()}
        true = spec0.true_inertia
        if referred:
            try:
                true = voltage_referred_model(mv).inertia
            except MotorParameterError:
                true = None
        info = base.controller_info()
        if info is not None:
            info = {**info, "gains": gains, "true_inertia": true}
        infos.append(
            {"parameters": {"motor_sim": plant_params}, "controller": info, "model_values": mv}
        )
    return infos


__all__ = ["PreparedChunk", "prepare"]

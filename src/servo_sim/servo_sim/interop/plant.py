"""A servo-sim model as python-control systems, with the names of the model file.

:func:`state_space` is the linear part ``x' = A x + B u, y = C x + D u`` (Coulomb friction and
other static nonlinear resistors left out); :func:`nonlinear_system` is the whole plant as an
``nlsys``, the friction law as is or, for python-control's own ODE solvers, smoothed: with the
discontinuous ``sign()`` friction 1 s of simulated time took RK45 10-13 s, LSODA > 90 s and Radau
failed, while ``tanh(flow / width)`` is solved in well under a second.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import control
import numpy as np

from motor_sim import models
from motor_sim.plant_settings import PlantSettings, resolve_settings
from motor_sim.statespace import StateEquations
from servo_sim.experiment import Experiment


def equations_of(
    source: Experiment | PlantSettings | str | Path, values: Mapping[str, float] | None = None
) -> StateEquations:
    """The state equations of an experiment, plant settings or model file (``values``
    override model values, as ``plant.model`` in an experiment)."""
    if isinstance(source, Experiment):
        source = source.plant_settings
    if not isinstance(source, PlantSettings):
        params: dict[str, Any] = {"model_file": str(source)}
        params.update({f"model.{k}": v for k, v in (values or {}).items()})
        source = resolve_settings(params)
    elif values:
        raise ValueError("values: give them with a model file, not with settings")
    return models.equations(source.model_file, source.model_values, source.plant_equations)


def state_space(
    source: Experiment | PlantSettings | str | Path,
    values: Mapping[str, float] | None = None,
    name: str = "plant",
) -> control.StateSpace:
    """The linear part as a named ``control.StateSpace`` (inputs, states, outputs as in the
    model: ``voltage``, ``load_torque``, ...; ``theta``, ``omega``, ``current``, ...)."""
    eqs = equations_of(source, values)
    return control.ss(
        eqs.A,
        eqs.B,
        eqs.C,
        eqs.D,
        name=name,
        inputs=list(eqs.input_names),
        outputs=list(eqs.output_names),
        states=list(eqs.state_names),
    )


def _laws(eqs: StateEquations, smoothing: float | None):
    laws = []
    for r in eqs.nonlinear:
        if smoothing is not None and r.coulomb_level is not None:
            level = r.coulomb_level
            laws.append(lambda flow, level=level: level * np.tanh(flow / smoothing))
        else:
            laws.append(r.law)
    return laws


def nonlinear_system(
    source: Experiment | PlantSettings | str | Path,
    values: Mapping[str, float] | None = None,
    smoothing: float | None = None,
    name: str = "plant",
) -> control.NonlinearIOSystem:
    """The whole plant as a named ``control.nlsys``.

    Parameters
    ----------
    smoothing
        None: the model's friction laws as they are (``level * sign(flow)``: exact, but hard
        for ODE solvers). A flow in the friction's flow units (rad/s): Coulomb laws become
        ``level * tanh(flow / smoothing)``, which python-control's solvers integrate quickly.
    """
    eqs = equations_of(source, values)
    if smoothing is not None and not smoothing > 0.0:
        raise ValueError(f"smoothing: must be > 0, got {smoothing!r}")
    laws = _laws(eqs, smoothing)
    flows_x = np.array([r.flow_state for r in eqs.nonlinear]).reshape(len(laws), eqs.n_states)
    flows_u = np.array([r.flow_input for r in eqs.nonlinear]).reshape(len(laws), -1)
    gains = np.array([r.effort_gain for r in eqs.nonlinear]).reshape(len(laws), eqs.n_states)
    out_gain = eqs.output_nonlinear_gain

    def efforts(x, u):
        flows = flows_x @ x + flows_u @ u
        return np.array([float(law(np.asarray(f))) for law, f in zip(laws, flows, strict=True)])

    def update(t, x, u, params):
        return eqs.A @ x + eqs.B @ u + gains.T @ efforts(x, u)

    def output(t, x, u, params):
        y = eqs.C @ x + eqs.D @ u
        if laws and out_gain is not None:
            y = y + out_gain @ efforts(x, u)
        return y

    return control.nlsys(
        update,
        output,
        name=name,
        inputs=list(eqs.input_names),
        outputs=list(eqs.output_names),
        states=list(eqs.state_names),
    )

"""Vectorised in-process runs: N parameter sets of one experiment stepped in lockstep at once.

:func:`simulate_batch` is :func:`servo_sim.sim.loop.simulate` for many variants of one closed-loop
experiment (a gain sweep, a Monte-Carlo over the plant's parameters) with every per-step
operation done on arrays of length N: the plant's exact zero-order-hold step as a stack of
``(N, n, n)`` transition matrices, the voltage saturation, and the PID or ARSMC law with the
same discretisation and the same order of floating-point operations as
:mod:`controllers.pid` and :mod:`controllers.arsmc`. The result of set ``i`` equals the single
run of that set up to round-off: the ``substeps`` exact substeps of a period are composed into
one map ``x -> Phi x + Gamma v`` (the input is held over the period, so this is the same map), which
sums in a different order than stepping them one by one (about 1e-16 relative per step; over
10^4 closed-loop steps the outputs agree to ~1e-14 and the law's signals to ~1e-11 absolute).

What may differ between the sets: numeric gains, the model's parameter values, the initial state
and the voltage limit. What must be the same: period, duration, substeps, reference, load profile,
the law and its string options (``antiwindup``, ``feedback``, ...). Only models without Coulomb
friction (or with level zero) and without other static nonlinearities are supported, because
stick/slip events make each set's step a different piecewise computation.
"""

from __future__ import annotations

import dataclasses
import math
import mmap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.linalg import expm

from controllers.registry import gains_from_parameters
from controllers.vectorised import ArsmcArrays, PidArrays, clamp_arrays
from motor_sim.plant import initial_state, period_to_ns
from motor_sim.plant_settings import MODEL_PREFIX, PlantSettings, plant_setup, resolve_settings
from motor_sim.profiles import parse_profile_text
from servo_sim.errors import ServoSimError
from servo_sim.experiment import Experiment
from servo_sim.sim.loop import PLANT_FIELDS, Trace

SUPPORTED_LAWS = ("pid", "arsmc")


class BatchError(ServoSimError, ValueError):
    """The experiments cannot be run as one batch; the message says which setting differs."""


@dataclass
class BatchTrace:
    """Per-set, per-step arrays of a batch run: ``(N, steps + 1)`` unless noted."""

    stamp_ns: np.ndarray
    plant: dict[str, np.ndarray]
    reference: dict[str, np.ndarray]
    command: np.ndarray
    signals: dict[str, np.ndarray]
    node: str
    load_torque: np.ndarray | None = None
    rejected_commands: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    clamped_commands: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def size(self) -> int:
        """Number of parameter sets N."""
        return self.command.shape[0]

    @property
    def steps(self) -> int:
        """Number of plant steps per set."""
        return len(self.stamp_ns) - 1

    def run(self, i: int) -> Trace:
        """Set ``i`` as the :class:`~servo_sim.sim.loop.Trace` its single run returns."""
        return Trace(
            stamp_ns=self.stamp_ns.copy(),
            plant={f: a[i].copy() for f, a in self.plant.items()},
            source=["", *[self.node] * self.steps],
            reference={q: a.copy() for q, a in self.reference.items()},
            commands={self.node: self.command[i].copy()},
            signals={self.node: {s: a[i].copy() for s, a in self.signals.items()}},
            load_torque=None if self.load_torque is None else self.load_torque.copy(),
            rejected_commands=int(self.rejected_commands[i]),
            clamped_commands=int(self.clamped_commands[i]),
        )


def variant(
    exp: Experiment,
    gains: Mapping[str, Any] | None = None,
    model: Mapping[str, float] | None = None,
    plant: Mapping[str, Any] | None = None,
) -> Experiment:
    """``exp`` with the first controller's ``gains``, ``model`` values or ``plant`` settings
    replaced, validated as the experiment loader validates them (raises GainError/PlantError)."""
    params = dict(exp.plant_params)
    params.update(plant or {})
    params.update({f"{MODEL_PREFIX}{k}": v for k, v in (model or {}).items()})
    settings = resolve_settings(params) if (model or plant) else exp.plant_settings
    controllers = exp.controllers
    if gains:
        first = controllers[0]
        merged = {**first.gains, **gains}
        gains_from_parameters(first.kind, merged)
        controllers = (dataclasses.replace(first, gains=merged), *controllers[1:])
    return dataclasses.replace(
        exp,
        duration=float(params["duration"]),
        plant_params=params,
        plant_settings=settings,
        controllers=controllers,
    )


# -- checks --


def _same(exps: Sequence[Experiment], what: str, get) -> Any:
    first = get(exps[0])
    for i, e in enumerate(exps[1:], start=1):
        if get(e) != first:
            raise BatchError(f"set {i}: {what} differs from set 0 ({get(e)!r} != {first!r})")
    return first


def _check(exps: Sequence[Experiment]) -> str:
    if not exps:
        raise BatchError("no experiments given")
    for i, e in enumerate(exps):
        if not e.closed_loop or e.reference is None:
            raise BatchError(f"set {i}: batch runs need a closed-loop experiment (reference)")
        if len(e.controllers) != 1:
            raise BatchError(f"set {i}: batch runs support exactly one controller")
    kind = _same(exps, "controller type", lambda e: e.controllers[0].kind)
    if kind not in SUPPORTED_LAWS:
        raise BatchError(f"controller type {kind!r}: batch supports {list(SUPPORTED_LAWS)}")
    _same(exps, "steps", lambda e: e.steps)
    _same(exps, "period", lambda e: e.plant_settings.period)
    _same(exps, "substeps", lambda e: e.plant_settings.substeps)
    _same(exps, "reference", lambda e: (e.reference.quantity, e.reference.spec))
    _same(exps, "load_torque_profile", lambda e: e.plant_settings.load_torque_profile)
    return kind


def _check_linear(eqs, i: int) -> None:
    for r in eqs.nonlinear:
        if r.coulomb_level is None:
            raise BatchError(
                f"set {i}: nonlinear element '{r.name}' (a static law) is not supported in batch"
            )
        if r.coulomb_level > 0.0:
            raise BatchError(
                f"set {i}: Coulomb friction '{r.name}' = {r.coulomb_level} is not supported in "
                "batch (stick/slip events); run these sets with servo_sim.sim.loop.simulate"
            )


def _plant_set(settings: PlantSettings) -> tuple[Any, np.ndarray, float]:
    """State equations, initial state and voltage limit as :func:`build_plant` sets them up
    (:func:`plant_setup`, :func:`initial_state`); the exponentials are taken for the whole batch
    at once instead of one ExactStepper per set."""
    eqs, initial, voltage_max = plant_setup(settings)
    return eqs, initial_state(eqs, initial), voltage_max


def _output_block(shape: tuple[int, ...]) -> np.ndarray:
    """An uninitialised float64 array backed by memory advised for huge pages.

    A 10 s, N = 1000 batch writes ~1.2 GB of outputs; with 4 KiB pages the page faults of the
    first touch of each row cost more than the writes themselves (BENCHMARKS.md, batch).
    Falls back to ``np.empty`` where madvise is not available.
    """
    size = math.prod(shape) * 8
    if size < (64 << 20) or not hasattr(mmap, "MADV_HUGEPAGE"):
        return np.empty(shape)
    memory = mmap.mmap(-1, size)
    memory.madvise(mmap.MADV_HUGEPAGE)
    return np.frombuffer(memory, dtype=np.float64).reshape(shape)


# -- the loop --


@dataclass
class BatchPlan:
    """What the loop needs, stacked over the N sets: made from experiments by
    :func:`plan_batch`, or straight from arrays of parameter values by a study
    (``servo_sim.study.fast_sets``) without one Experiment per set."""

    template: Experiment  # period, steps, reference, load profile and law of every set
    kind: str
    eqs: Any  # the first set's StateEquations: names, input defaults, nonlinear elements
    A: np.ndarray  # (N, states, states)
    B: np.ndarray  # (N, states, inputs)
    G: np.ndarray  # (N, states, nonlinear elements): their effort gains
    C: np.ndarray  # (N, outputs, states)
    D: np.ndarray  # (N, outputs, inputs)
    x0: np.ndarray  # (N, states)
    vmax: np.ndarray  # (N,) voltage limits, inf without saturation
    gains: Sequence[Any]  # one validated Gains object per set

    @property
    def size(self) -> int:
        """Number of sets N."""
        return len(self.vmax)


def simulate_batch(exps: Sequence[Experiment]) -> BatchTrace:
    """Run every experiment of ``exps`` at once; set ``i`` equals ``simulate(exps[i])``.

    Raises :class:`BatchError` when the experiments differ in more than numeric gains, model
    values, initial state and voltage limit, or when a model has Coulomb friction.
    """
    return run_plan(plan_batch(exps))


def plan_batch(exps: Sequence[Experiment]) -> BatchPlan:
    """The :class:`BatchPlan` of ``exps`` (checked as :func:`simulate_batch` documents)."""
    kind = _check(exps)
    built: dict[str, tuple[Any, np.ndarray, float]] = {}
    sets = []
    for e in exps:  # sets that share every plant setting (a gain sweep) share one set-up
        key = repr(sorted(e.plant_params.items()))
        if key not in built:
            built[key] = _plant_set(e.plant_settings)
        sets.append(built[key])
    for i, (eqs, _, _) in enumerate(sets):
        _check_linear(eqs, i)
    all_eqs = [s[0] for s in sets]
    _same(all_eqs, "input names", lambda q: q.input_names)
    _same(all_eqs, "output names", lambda q: q.output_names)
    _same(all_eqs, "states", lambda q: q.state_names)
    _same(all_eqs, "nonlinear elements", lambda q: len(q.nonlinear))
    n_st, n_nl = all_eqs[0].n_states, len(all_eqs[0].nonlinear)
    G = np.zeros((len(exps), n_st, n_nl))
    for k, q in enumerate(all_eqs):
        for j, r in enumerate(q.nonlinear):
            G[k, :, j] = r.effort_gain
    return BatchPlan(
        template=exps[0],
        kind=kind,
        eqs=all_eqs[0],
        A=np.stack([q.A for q in all_eqs]),
        B=np.stack([q.B for q in all_eqs]),
        G=G,
        C=np.stack([q.C for q in all_eqs]),
        D=np.stack([q.D for q in all_eqs]),
        x0=np.stack([s[1] for s in sets]),
        vmax=np.array([s[2] for s in sets]),
        gains=[gains_from_parameters(e.controllers[0].kind, e.controllers[0].gains) for e in exps],
    )


def run_plan(plan: BatchPlan) -> BatchTrace:
    """Step every set of ``plan`` in lockstep (the loop of :func:`simulate_batch`)."""
    exps = [plan.template]
    kind, eqs0 = plan.kind, plan.eqs
    n_sets, steps = plan.size, exps[0].steps
    n = steps + 1
    period_ns = period_to_ns(exps[0].plant_settings.period)
    period = period_ns * 1e-9
    # As ExactStepper: substeps only with nonlinear elements, the extended input is
    # [u, nonlinear efforts] and the efforts are all zero here.
    n_nl = len(eqs0.nonlinear)
    substeps = exps[0].plant_settings.substeps if n_nl else 1
    h_sub = period / substeps
    n_st, n_in = eqs0.n_states, len(eqs0.input_names)
    M = np.zeros((n_sets, n_st + n_in + n_nl, n_st + n_in + n_nl))
    M[:, :n_st, :n_st] = plan.A
    M[:, :n_st, n_st : n_st + n_in] = plan.B
    M[:, :n_st, n_st + n_in :] = plan.G
    E = expm(M * h_sub)  # one call for the whole stack
    phi_sub, gamma_sub = E[:, :n_st, :n_st], E[:, :n_st, n_st:]
    # The substeps of one period composed into one map (the input is held over the period):
    # Phi = phi^S, Gamma = sum_j phi^j gamma. Equal to S sequential substeps up to round-off.
    phi, gamma = phi_sub.copy(), gamma_sub.copy()
    for _ in range(substeps - 1):
        gamma = phi_sub @ gamma + gamma_sub
        phi = phi_sub @ phi
    # One product per step: [x, v] -> Phi x + Gamma v. Sets are the last axis throughout the
    # loop (einsum over contiguous rows is ~3x faster than with the sets first).
    step_map = np.ascontiguousarray(np.concatenate([phi, gamma], axis=2).transpose(1, 2, 0))
    C = np.ascontiguousarray(plan.C.transpose(1, 2, 0))
    D = np.ascontiguousarray(plan.D.transpose(1, 2, 0))
    x = np.ascontiguousarray(plan.x0.T)
    v = np.zeros((n_in + n_nl, n_sets))
    v[:n_in] = np.array([eqs0.input_defaults.get(name, 0.0) for name in eqs0.input_names])[:, None]
    i_volt, i_load = eqs0.input_index("voltage"), eqs0.input_index("load_torque")
    vmax = plan.vmax
    rows = {q: eqs0.output_index(q) for q in PLANT_FIELDS if q in eqs0.output_names}

    spec = exps[0].controllers[0]
    gains = plan.gains
    law = PidArrays(gains) if kind == "pid" else ArsmcArrays(gains)
    tach_fed = kind == "pid" and law.g["feedback"] == "tach_voltage"
    reference = exps[0].reference.generator()
    load_profile = parse_profile_text(
        "load_torque_profile", exps[0].plant_settings.load_torque_profile
    )

    # Time-major while stepping (contiguous row writes), returned as (N, steps + 1) transposed
    # views: copying gigabytes into set-major order cost a fifth of a 10 s, N = 1000 batch.
    block = _output_block((len(PLANT_FIELDS) + 1 + len(law.SIGNALS), n, n_sets))
    plant_out = dict(zip(PLANT_FIELDS, block, strict=False))
    refs = {q: np.empty(n) for q in ("theta", "omega", "accel")}
    command = block[len(PLANT_FIELDS)]
    signals = dict(zip(law.SIGNALS, block[len(PLANT_FIELDS) + 1 :], strict=True))
    load_trace = np.empty(steps) if load_profile is not None else None
    rejected = np.zeros(n_sets, dtype=int)
    clamped = np.zeros(n_sets, dtype=int)
    t_prev = np.zeros(n_sets)
    started = np.zeros(n_sets, dtype=bool)
    nan_row = np.full(n_sets, np.nan)
    u_in = v[:n_in]
    for k in range(n):
        y = np.einsum("ijk,jk->ik", C, x) + np.einsum("ijk,jk->ik", D, u_in)
        for f in PLANT_FIELDS:
            if f == "voltage":
                plant_out[f][k] = u_in[i_volt]
            elif f in rows:
                plant_out[f][k] = y[rows[f]]
            else:
                plant_out[f][k] = nan_row
        t = (k * period_ns) * 1e-9
        ref = reference(t)
        ref_t = (ref.theta, ref.omega, ref.accel)
        refs["theta"][k], refs["omega"][k], refs["accel"][k] = ref_t
        theta = plant_out["theta"][k]
        omega = plant_out["omega"][k]
        tach = plant_out["tach_voltage"][k] if tach_fed else nan_row
        ok = np.logical_and.reduce(
            [np.isfinite(a) for a in law.required(theta, omega, tach, ref_t)]
        )
        dt = np.where(started, t - t_prev, 0.0)
        values = law.step(dt, ok, theta, omega, tach, ref_t)
        if ok.all():  # the common case: no masking needed
            for name, column in signals.items():
                column[k] = values[name]
            u_cmd = values["u"]
            t_prev = np.full(n_sets, t)
            started[:] = True
        else:
            for name, column in signals.items():
                column[k] = np.where(ok, values[name], np.nan)
            u_cmd = np.where(ok, values["u"], np.nan)
            t_prev = np.where(ok, t, t_prev)
            started |= ok
        command[k] = u_cmd
        if k == steps:
            break
        load = 0.0
        if load_profile is not None:
            load = load_profile(t).value
            load_trace[k] = load
        finite = np.isfinite(u_cmd)
        rejected += ~finite
        applied = np.where(finite, clamp_arrays(u_cmd, -vmax, vmax), u_in[i_volt])
        clamped += finite & (applied != u_cmd)
        v[i_volt] = applied
        v[i_load] = float(load)
        x = np.einsum("ijk,jk->ik", step_map, np.concatenate([x, v], axis=0))
    return BatchTrace(
        stamp_ns=np.arange(n, dtype=np.int64) * period_ns,
        plant={f: a.T for f, a in plant_out.items()},
        reference=refs,
        command=command.T,
        signals={name: a.T for name, a in signals.items()},
        node=spec.node,
        load_torque=load_trace,
        rejected_commands=rejected,
        clamped_commands=clamped,
    )


__all__ = [
    "SUPPORTED_LAWS",
    "BatchError",
    "BatchPlan",
    "BatchTrace",
    "plan_batch",
    "run_plan",
    "simulate_batch",
    "variant",
]

"""A controller that is a bond graph: any controller model file run as a sampled control law.

The model's inputs are expressions of what the drive measures and the reference provides
(``theta, omega, tach_voltage, theta_d, omega_d, accel_d`` and the gain ``tach_constant``), e.g.
``error = tach_constant * omega_d - tach_voltage`` for the op-amp PID of Fig 8; the command is
one of its outputs; every output is a signal. The stated sampling rule:

* ``zoh``: the inputs sampled at update k are held until update k + 1 and the state is advanced
  over the elapsed interval exactly (matrix exponential) for a linear model, or by RK4 with
  ``substeps`` steps for a nonlinear one; the output is ``y_k = g(x_k, u_k)``. This is
  ``c2d(..., 'zoh')`` of the controller, so it equals any block form discretized the same way.
* ``euler``: ``y_k = g(x_k, u_k)`` first, then ``x += dt f(x_k, u_k)`` over the interval just
  elapsed, clipped to ``state_limits``: the update order of ``controllers/arsmc.py``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers.base import ControlLaw, Gains, Measurement, Reference, clamp
from motor_sim.rk4 import rk4_steps

DISCRETIZATIONS = ("zoh", "euler")
FEEDBACKS = ("tach_voltage", "state")
CHANNELS = ("theta", "omega", "tach_voltage", "theta_d", "omega_d", "accel_d", "tach_constant")


@dataclass(frozen=True)
class BondGraphGains(Gains):
    """What :class:`BondGraphLaw` runs and how it reads and drives the plant.

    Attributes
    ----------
    model_file
        Controller bond graph model file (``config/models/*.yaml``).
    inputs
        ``input = expression`` per model input, separated by ``;``, over theta, omega,
        tach_voltage, theta_d, omega_d, accel_d and tach_constant; inputs not named keep their
        model default.
    command
        Model output sent as the voltage command.
    parameters
        Model parameter values ``name=value`` separated by ``;`` (the rest keep their defaults).
    discretization
        ``"zoh"`` (exact for linear models) or ``"euler"`` (the ARSMC's update order).
    substeps
        RK4 steps per update for a nonlinear model under ``zoh`` (>= 1).
    state_limits
        ``state = low, high`` per state, separated by ``;`` (model parameter expressions): the
        clip after each ``euler`` update.
    feedback
        ``"tach_voltage"`` (the node also subscribes to the tachogenerator) or ``"state"``.
    tach_constant
        Tachogenerator constant in V s/rad (> 0), usable in ``inputs``.
    u_min, u_max
        Command clamp, ``u_min < u_max`` (infinite allowed).
    """

    model_file: str = ""
    inputs: str = ""
    command: str = "u"
    parameters: str = ""
    discretization: str = "zoh"
    substeps: float = 10.0
    state_limits: str = ""
    feedback: str = "tach_voltage"
    tach_constant: float = 1.0
    u_min: float = -math.inf
    u_max: float = math.inf

    def validate(self) -> None:
        """Raise :class:`GainError` naming the first bad parameter (the model is checked too)."""
        super().validate()
        for name in ("model_file", "inputs", "command", "parameters", "state_limits"):
            if not isinstance(getattr(self, name), str):
                self._fail(name, getattr(self, name), "must be a string")
        self._choice("discretization", DISCRETIZATIONS)
        self._choice("feedback", FEEDBACKS)
        self._positive("tach_constant")
        self._ordered("u_min", "u_max")
        if self._real("substeps") < 1 or self.substeps != int(self.substeps):
            self._fail("substeps", self.substeps, "must be an integer >= 1")
        if not self.model_file:
            self._fail("model_file", self.model_file, "must name a controller model file")
        try:
            _program(self)
        except (ValueError, OSError) as err:
            self._fail(_blame(err), getattr(self, _blame(err)), str(err))


class _ProgramError(ValueError):
    """A gain that does not fit the model; ``gain`` names it."""

    def __init__(self, gain: str, message: str) -> None:
        super().__init__(message)
        self.gain = gain


def _blame(err: Exception) -> str:
    return err.gain if isinstance(err, _ProgramError) else "model_file"


def _pairs(text: str, gain: str) -> list[tuple[str, str]]:
    """``a = x; b = y`` as ``[(a, x), (b, y)]``."""
    out = []
    for item in (p.strip() for p in text.split(";")):
        if not item:
            continue
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise _ProgramError(gain, f"{item!r}: expected 'name = value'")
        out.append((name.strip(), value.strip()))
    return out


@dataclass(frozen=True, eq=False)
class _Program:
    """The compiled controller: how to read inputs, step the state and read the outputs."""

    outputs: tuple[str, ...]
    command_index: int
    read_inputs: Callable[..., list[float]]
    uses_tach: bool
    x0: np.ndarray
    linear: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None
    derivative: Callable[[np.ndarray, np.ndarray], np.ndarray]
    output_fn: Callable[[np.ndarray, np.ndarray], np.ndarray]
    limits: tuple[tuple[int, float, float], ...]
    #: A nonlinear model's ``[*y, *x']`` on floats in one call (None for a linear one).
    outputs_and_derivative: Callable[[list[float], list[float]], list[float]] | None = None


def _program(g: BondGraphGains) -> _Program:
    return _compile(
        str(Path(g.model_file).resolve()), g.inputs, g.command, g.parameters, g.state_limits
    )


def _affine(a: np.ndarray, b: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``a x + b u`` (a linear model's x' or y; a module function, so a program pickles)."""
    return a @ x + b @ u


@functools.lru_cache(maxsize=32)
def _compile(path: str, inputs: str, command: str, parameters: str, limits: str) -> _Program:
    """Compile once per model file and text settings (sweeps and the node share the work), and
    keep the program on disk (:mod:`motor_sim.model_cache`) keyed by the model file's bytes,
    the settings and this code: a node or a run then starts without sympy (0.7 s here)."""
    from motor_sim import model_cache

    derive = functools.partial(_derive_program, path, inputs, command, parameters, limits)
    try:
        digest = model_cache.file_digest(path)
    except OSError:
        return derive()  # the derivation says what is wrong with the file
    name = model_cache.key(digest, inputs, command, parameters, limits, _code_digest())
    return model_cache.cached("controller", name, derive)


@functools.lru_cache(maxsize=1)
def _code_digest() -> str:
    """This module's source, part of every stored program's key."""
    from motor_sim import model_cache

    return model_cache.file_digest(__file__)


def _derive_program(path: str, inputs: str, command: str, parameters: str, limits: str) -> _Program:
    """The program of the model file at ``path`` with these settings (sympy)."""
    import sympy as sp  # lazy: only deriving a bond-graph controller needs it

    from motor_sim.bondgraph import BondGraphError, derive, derive_symbolic, load_model
    from motor_sim.bondgraph.expressions import ExpressionError, parse_expression
    from motor_sim.bondgraph.general import derive_general
    from motor_sim.compiled import lambdify

    try:
        model = load_model(path)
    except BondGraphError as err:
        raise _ProgramError("model_file", str(err)) from None
    values = {}
    for name, text in _pairs(parameters, "parameters"):
        try:
            values[name] = float(text)
        except ValueError:
            raise _ProgramError("parameters", f"{name} = {text!r}: expected a number") from None
    try:
        resolved = model.resolve_values(values)
        sym = derive_symbolic(model)
    except BondGraphError as err:
        raise _ProgramError("parameters", str(err)) from None
    input_names = [str(u) for u in sym.inputs]
    channels = {c: sp.Symbol(c, real=True) for c in CHANNELS}
    defaults = model.input_defaults()
    exprs = {name: sp.Float(defaults[name]) for name in input_names}
    for name, text in _pairs(inputs, "inputs"):
        if name not in exprs:
            raise _ProgramError(
                "inputs", f"model '{model.name}' has no input {name!r} (inputs: {input_names})"
            )
        try:
            exprs[name] = parse_expression(text, channels)
        except ExpressionError as err:
            raise _ProgramError("inputs", str(err)) from None
    outputs = tuple(sym.outputs)
    if command not in outputs:
        raise _ProgramError(
            "command", f"model '{model.name}' has no output {command!r} (outputs: {list(outputs)})"
        )
    args = [channels[c] for c in CHANNELS]
    read = lambdify(args, [exprs[n] for n in input_names])
    used = set().union(*(e.free_symbols for e in exprs.values()))
    states = [str(x) for x in sym.states]
    clip = []
    params = model.symbols()
    for name, text in _pairs(limits, "state_limits"):
        if name not in states:
            raise _ProgramError("state_limits", f"no state {name!r} (states: {states})")
        low, _, high = text.partition(",")
        try:
            bounds = [
                float(parse_expression(t, params).subs({params[k]: v for k, v in resolved.items()}))
                for t in (low, high)
            ]
        except (ExpressionError, TypeError) as err:
            raise _ProgramError("state_limits", f"{name}: {err}") from None
        clip.append((states.index(name), bounds[0], bounds[1]))
    linear = None
    both = None
    if sym.is_linear_form and not sym.resistors:
        eqs = derive(model, resolved)
        linear = (eqs.A, eqs.B, eqs.C, eqs.D)
        x0 = eqs.initial_state if eqs.initial_state is not None else np.zeros(eqs.n_states)
        derivative = functools.partial(_affine, eqs.A, eqs.B)
        output_fn = functools.partial(_affine, eqs.C, eqs.D)
    else:
        gen = derive_general(model, resolved)
        x0 = gen.initial_state
        derivative, output_fn, both = gen.functions()
    return _Program(
        outputs=outputs,
        command_index=outputs.index(command),
        read_inputs=read,
        uses_tach=channels["tach_voltage"] in used,
        x0=np.array(x0, dtype=float),
        linear=linear,
        derivative=derivative,
        output_fn=output_fn,
        limits=tuple(clip),
        outputs_and_derivative=both,
    )


@functools.lru_cache(maxsize=64)
def _zoh(program: _Program, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold matrices over ``dt`` (one per distinct interval)."""
    from motor_sim.integrator import zoh_matrices

    a, b, _, _ = program.linear
    return zoh_matrices(a, b, dt)


def model_signals(gains: BondGraphGains) -> tuple[str, ...]:
    """The signals a bond-graph law publishes: every output of its model, in file order."""
    return _program(gains).outputs


class BondGraphLaw(ControlLaw[BondGraphGains]):
    """Runs a controller bond graph at the update times it is called with (see module doc)."""

    GAINS = BondGraphGains

    def __init__(self, gains: BondGraphGains) -> None:
        self._check_type(gains)
        gains.validate()
        self._program = _program(gains)
        self.SIGNALS = self._program.outputs
        super().__init__(gains)

    def _reset_state(self) -> None:
        self._x = self._program.x0.copy()
        self._u_prev: np.ndarray | None = None

    def _gains_changed(self, old: BondGraphGains) -> None:
        program = _program(self._gains)
        if program.outputs != self._program.outputs or len(program.x0) != len(self._x):
            raise ValueError("model_file: a change must keep the model's states and outputs")
        self._program = program

    @property
    def state(self) -> np.ndarray:
        """The controller's state vector (charges, momenta) after the last update."""
        return self._x.copy()

    def _inputs(self, measurement: Measurement, reference: Reference) -> tuple[float, ...]:
        return tuple(self._read(measurement, reference))

    def _read(self, m: Measurement, r: Reference) -> list[float]:
        tach = m.tach_voltage if self._program.uses_tach else 0.0
        return self._program.read_inputs(
            m.theta, m.omega, tach, r.theta, r.omega, r.accel, self._gains.tach_constant
        )

    def _step(
        self, dt: float, measurement: Measurement, reference: Reference
    ) -> tuple[float, tuple[float, ...]]:
        g, p = self._gains, self._program
        if g.discretization == "euler" and p.outputs_and_derivative is not None:
            return self._euler_floats(dt, self._read(measurement, reference))
        u = np.array(self._read(measurement, reference), dtype=float)
        if g.discretization == "zoh" and dt > 0.0 and self._u_prev is not None:
            self._x = self._advance(self._x, self._u_prev, dt)
        y = p.output_fn(self._x, u)
        if g.discretization == "euler" and dt > 0.0:
            x = self._x + dt * p.derivative(self._x, u)
            for i, low, high in p.limits:
                x[i] = clamp(x[i], low, high)
            self._x = x
        self._u_prev = u
        command = clamp(float(y[p.command_index]), g.u_min, g.u_max)
        return command, tuple(float(v) for v in y)

    def _euler_floats(self, dt: float, u: list[float]) -> tuple[float, tuple[float, ...]]:
        """The ``euler`` update of a nonlinear model on Python floats: the same operations in
        the same order as the numpy form, without a numpy call per term."""
        p, g = self._program, self._gains
        x = self._x.tolist()
        values = p.outputs_and_derivative(x, u)
        n = len(p.outputs)
        y = [float(v) for v in values[:n]]
        if dt > 0.0:
            x = [xi + dt * float(di) for xi, di in zip(x, values[n:], strict=True)]
            for i, low, high in p.limits:
                x[i] = clamp(x[i], low, high)
            self._x = np.array(x)
        self._u_prev = np.array(u, dtype=float)
        command = clamp(y[p.command_index], g.u_min, g.u_max)
        return command, tuple(y)

    def _advance(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        p = self._program
        if p.linear is not None:
            phi, gamma = _zoh(p, dt)
            return phi @ x + gamma @ u
        return rk4_steps(p.derivative, x, u, dt, int(self._gains.substeps))

    def _snapshot(self):
        snap = super()._snapshot()
        snap["_x"] = self._x.copy()
        return snap


__all__ = ["BondGraphGains", "BondGraphLaw", "model_signals"]

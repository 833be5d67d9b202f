"""State equations in the form the integrator consumes, shared by the bond graph and the ODEs.

The form is ``x' = A x + B u + G r(F x + H u)`` with outputs ``y = C x + D u + E r(...)``, where
``r`` collects the nonlinear resistors (Coulomb friction and other static laws) whose flow is a
linear function of state and input and whose effort enters linearly. Keeping the nonlinearity this
narrow lets the linear part be advanced exactly by the matrix exponential.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

EffortLaw = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class CoulombLaw:
    """``level * sign(flow)`` as a picklable object of this sympy-free module (for the cache)."""

    level: float

    def __call__(self, flow: np.ndarray) -> np.ndarray:
        return self.level * np.sign(flow)


@dataclass(frozen=True)
class NonlinearResistor:
    """A static nonlinear R element: ``effort = law(flow)`` with ``flow = F_row @ x + H_row @ u``.

    ``coulomb_level`` is set when the law is ``level * sign(flow)``, so the integrator can treat
    the discontinuity at zero flow (sticking) exactly instead of chattering through it.
    """

    name: str
    law: EffortLaw
    flow_state: np.ndarray
    flow_input: np.ndarray
    effort_gain: np.ndarray
    coulomb_level: float | None = None


@dataclass(frozen=True)
class StateEquations:
    """Numeric state equations with named states, inputs and outputs (SI units throughout)."""

    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    nonlinear: tuple[NonlinearResistor, ...] = ()
    output_nonlinear_gain: np.ndarray | None = None
    input_defaults: dict[str, float] = field(default_factory=dict)
    #: Initial state from the model's ``initial:`` block (``None``: all zero).
    initial_state: np.ndarray | None = None
    #: The input the plant's command drives: the terminal voltage, or the reference (``v_ref``)
    #: of a closed-loop model run as the plant (a whole-loop run).
    command_input: str = "voltage"

    @property
    def n_states(self) -> int:
        """Number of states."""
        return len(self.state_names)

    def state_index(self, name: str) -> int:
        """Index of the state called ``name``."""
        return self.state_names.index(name)

    def input_index(self, name: str) -> int:
        """Index of the input called ``name``."""
        return self.input_names.index(name)

    def output_index(self, name: str) -> int:
        """Index of the output called ``name``."""
        return self.output_names.index(name)

    def nonlinear_efforts(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Efforts of the nonlinear resistors at state ``x`` and input ``u``."""
        return np.array(
            [float(r.law(np.asarray(r.flow_state @ x + r.flow_input @ u))) for r in self.nonlinear]
        )

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Right-hand side ``x'`` at state ``x`` and input ``u``."""
        dx = self.A @ x + self.B @ u
        for r, e in zip(self.nonlinear, self.nonlinear_efforts(x, u), strict=True):
            dx = dx + r.effort_gain * e
        return dx

    def outputs(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Output vector ``y`` at state ``x`` and input ``u``."""
        y = self.C @ x + self.D @ u
        if self.nonlinear and self.output_nonlinear_gain is not None:
            y = y + self.output_nonlinear_gain @ self.nonlinear_efforts(x, u)
        return y

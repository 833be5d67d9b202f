"""Sampled-data limits of the sliding-mode laws: the longest control period that keeps them stable.

Near the surface the SMC and ARSMC laws act on ``s`` alone: with ``J theta'' = u - b theta' + d``,
the equivalent-control part cancels the ``c e'`` and ``theta_d''`` terms, and what is left is
``J s' = -g s - b s + (slow terms)`` with ``g`` the linear reaching gain of the law (``k_s`` for
the ARSMC's ``-k_s s``; inside a boundary layer ``sat(s/phi)`` also ``k/phi``). Sampled with
period T and held (zero-order hold) while the damping b acts continuously:

    s[n+1] = rho s[n],   rho = a - (1 - a) g/b,   a = exp(-b T/J)

so the sampled s-loop is stable while ``rho > -1``, i.e. ``T < (2 J/b) artanh(b/g)`` (no limit
when ``b >= g``), which tends to ``2 J/g`` as ``b -> 0``, and it does not alternate in sign
(no period-2 oscillation) while ``rho > 0``, i.e. ``T < (J/b) ln(1 + b/g)``. Explicit Euler
with the damping sampled too gives the familiar ``T < 2 J/(g + b)``, slightly shorter. The sign
term adds a bounded chatter of one step's change of s, ``k T/J`` (ARSMC; ``k T`` for the SMC,
whose k is an acceleration), which a boundary layer wider than that band removes.

That bound neglects the armature inductance L, as the law's design does. The exact test is the
sampled loop of the law's linear part ``u = J_hat theta_d'' - g c e - (J_hat c + g) e'`` (J_hat
fixed) around the exact zero-order-hold discretisation of the whole plant, inductance included
(:class:`LinearPlant`): stable while the spectral radius of ``Phi + Gamma K`` is below 1
(:func:`loop_radius`, :func:`loop_max_stable_period`). The current's lag softens each held step,
so the limit is longer than the first-order bound (for the motor of section 4.4: about 0.70 ms
for g = 80 and 1.0 ms for g = 50, against 0.50 and 0.80 ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from controllers.arsmc import ArsmcGains
from controllers.smc import SmcGains


def reaching_gain(gains: ArsmcGains | SmcGains) -> float:
    """Linear gain g of the law on s near s = 0 (effort s/rad): ``k_s`` (+ ``k/phi`` in a layer).

    For the SMC, ``u = J(... - k sw(s))``: g = ``J k/phi`` in a layer, 0 with ``sign`` (all of
    its action is the bounded switching term).
    """
    layer = gains.boundary_layer != "sign"
    if isinstance(gains, ArsmcGains):
        return gains.k_s + (gains.k / gains.boundary_width if layer else 0.0)
    return gains.inertia * gains.k / gains.boundary_width if layer else 0.0


def max_stable_period(inertia: float, gain: float, damping: float = 0.0) -> float:
    """Longest period T (s) with a stable sampled s-loop: ``(2J/b) artanh(b/g)`` (``2J/g`` at b=0).

    ``inertia`` J and ``damping`` b of the plant as the law sees it (V s^2/rad and V s/rad for
    the voltage-referred motor), ``gain`` g from :func:`reaching_gain`; ``inf`` when g <= b.
    """
    _check(inertia, gain, damping)
    if gain <= damping:
        return math.inf
    if damping == 0.0:
        return 2.0 * inertia / gain
    return 2.0 * inertia / damping * math.atanh(damping / gain)


def max_monotone_period(inertia: float, gain: float, damping: float = 0.0) -> float:
    """Longest T (s) with a positive sampled pole (s decays without alternating sign):
    ``(J/b) ln(1 + b/g)`` (``J/g`` at b = 0); ``inf`` when g = 0."""
    _check(inertia, gain, damping)
    if gain == 0.0:
        return math.inf
    if damping == 0.0:
        return inertia / gain
    return inertia / damping * math.log1p(damping / gain)


def euler_max_period(inertia: float, gain: float, damping: float = 0.0) -> float:
    """The explicit-Euler bound ``2J/(g + b)`` (damping sampled too): slightly conservative."""
    _check(inertia, gain, damping)
    return math.inf if gain + damping == 0.0 else 2.0 * inertia / (gain + damping)


def sampled_pole(inertia: float, gain: float, damping: float, period: float) -> float:
    """rho of ``s[n+1] = rho s[n]``: the law's linear part, the plant's damping continuous."""
    _check(inertia, gain, damping)
    if damping == 0.0:
        return 1.0 - gain * period / inertia
    a = math.exp(-damping * period / inertia)
    return a - (1.0 - a) * gain / damping


def sign_chatter_band(inertia: float, k: float, period: float) -> float:
    """Change of s in one period due to ``k sign(s)`` alone: ``k T/J`` (rad/s)."""
    if inertia <= 0.0 or period <= 0.0 or k < 0.0:
        raise ValueError(f"inertia = {inertia}, period = {period}, k = {k}: need J, T > 0, k >= 0")
    return k * period / inertia


def linear_feedback(
    gains: ArsmcGains | SmcGains, inertia_estimate: float | None = None
) -> tuple[float, float]:
    """``(k_e, k_de)`` of the law near s = 0: ``u = J_hat theta_d'' - k_e e - k_de e'``.

    From ``u = J_hat w - g s`` with ``w = theta_d'' - c e'`` and ``s = c e + e'``:
    ``k_e = g c`` (effort/rad) and ``k_de = J_hat c + g`` (effort s/rad). J_hat is the ARSMC's
    ``inertia_estimate`` (default: its design value, :attr:`ArsmcGains.initial_estimate`) or the
    SMC's fixed ``inertia``.
    """
    g = reaching_gain(gains)
    if isinstance(gains, ArsmcGains):
        j_hat = gains.initial_estimate if inertia_estimate is None else inertia_estimate
    else:
        j_hat = gains.inertia
    if not (math.isfinite(j_hat) and j_hat > 0.0):
        raise ValueError(f"inertia_estimate = {j_hat}: must be a finite number > 0")
    return g * gains.c, j_hat * gains.c + g


@dataclass(frozen=True)
class LinearPlant:
    """The plant's linear part ``x' = a x + b u`` with ``theta = theta_row x``, ``omega =
    omega_row x`` (SI; u the command, V for the motor): the whole model, inductance included."""

    a: np.ndarray
    b: np.ndarray
    theta_row: np.ndarray
    omega_row: np.ndarray

    def __post_init__(self) -> None:
        n = self.a.shape[0] if self.a.ndim == 2 else -1
        shapes = (self.a.shape, self.b.shape, self.theta_row.shape, self.omega_row.shape)
        if n < 1 or shapes != ((n, n), (n,), (n,), (n,)):
            raise ValueError(
                f"LinearPlant: need a (n, n) and b, theta_row, omega_row (n,): {shapes}"
            )

    @classmethod
    def from_equations(cls, eqs: Any) -> LinearPlant:
        """The linear part of ``motor_sim.statespace.StateEquations`` (its ``A``, the column of
        its command input in ``B``, the rows of ``theta`` and ``omega`` in ``C``); nonlinear
        resistors (Coulomb friction) are left out. A feedthrough of the command to theta or
        omega (an algebraic loop) is refused."""
        u = eqs.input_index(eqs.command_input)
        rows = [eqs.output_index(name) for name in ("theta", "omega")]
        if np.any(np.asarray(eqs.D)[rows, u] != 0.0):
            raise ValueError("LinearPlant: the command feeds through to theta or omega")
        c = np.asarray(eqs.C, dtype=float)
        return cls(
            np.asarray(eqs.A, dtype=float),
            np.asarray(eqs.B, dtype=float)[:, u].copy(),
            c[rows[0]].copy(),
            c[rows[1]].copy(),
        )

    def discretised(self, period: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi, Gamma)`` of ``x[n+1] = Phi x[n] + Gamma u[n]``: u held over each period."""
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"period = {period}: must be a finite number > 0 s")
        n = self.a.shape[0]
        block = np.zeros((n + 1, n + 1))
        block[:n, :n], block[:n, n] = self.a, self.b
        m = expm(block * period)
        return m[:n, :n], m[:n, n]


def loop_matrix(
    plant: LinearPlant,
    gains: ArsmcGains | SmcGains,
    period: float,
    inertia_estimate: float | None = None,
) -> np.ndarray:
    """``Phi + Gamma K``: the sampled loop of the law's linear part (:func:`linear_feedback`,
    the reference's terms are forcing only) around the held plant, sampled at ``period`` s."""
    k_e, k_de = linear_feedback(gains, inertia_estimate)
    phi, gamma = plant.discretised(period)
    feedback = -(k_e * plant.theta_row + k_de * plant.omega_row)
    return phi + np.outer(gamma, feedback)


def loop_radius(
    plant: LinearPlant,
    gains: ArsmcGains | SmcGains,
    period: float,
    inertia_estimate: float | None = None,
) -> float:
    """Spectral radius of :func:`loop_matrix`: the sampled loop is stable iff it is < 1."""
    matrix = loop_matrix(plant, gains, period, inertia_estimate)
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def loop_max_stable_period(
    plant: LinearPlant,
    gains: ArsmcGains | SmcGains,
    inertia_estimate: float | None = None,
    longest: float = 1.0,
    points: int = 600,
) -> float:
    """The shortest period (s) at which the exact sampled loop's spectral radius reaches 1.

    Scanned on ``points`` log-spaced periods from 1e-3 of the fastest closed-loop time constant
    to ``longest`` and refined by root finding; ``inf`` when it stays below 1 up to ``longest``,
    0 when the continuous loop itself is unstable (the radius then exceeds 1 at any short T).
    """
    k_e, k_de = linear_feedback(gains, inertia_estimate)
    continuous = plant.a + np.outer(plant.b, -(k_e * plant.theta_row + k_de * plant.omega_row))
    poles = np.linalg.eigvals(continuous)
    if np.max(poles.real) >= 0.0:
        return 0.0
    periods = np.geomspace(1e-3 / np.max(np.abs(poles)), longest, points)

    def excess(period: float) -> float:
        return loop_radius(plant, gains, period, inertia_estimate) - 1.0

    previous = float(periods[0])
    for period in periods[1:]:
        if excess(float(period)) >= 0.0:
            return float(brentq(excess, previous, float(period), xtol=1e-12, rtol=1e-10))
        previous = float(period)
    return math.inf


@dataclass(frozen=True)
class SamplingReport:
    """The bounds of one law on one plant, for a period T (all times in s, rates in Hz).

    ``max_stable_period`` and ``pole`` are the first-order (inductance-free) s-loop;
    ``loop_max_stable_period`` and ``loop_radius`` the exact sampled loop of the whole plant
    (None when no :class:`LinearPlant` was given).
    """

    period: float
    gain: float
    max_stable_period: float
    max_monotone_period: float
    euler_max_period: float
    pole: float
    chatter_band: float
    loop_max_stable_period: float | None = None
    loop_radius: float | None = None

    @property
    def min_stable_rate(self) -> float:
        """1 / max_stable_period (Hz): below this rate the sampled s-loop diverges."""
        return 0.0 if math.isinf(self.max_stable_period) else 1.0 / self.max_stable_period

    @property
    def stable(self) -> bool:
        """Whether the first-order sampled s-loop is stable at this period (|rho| < 1)."""
        return abs(self.pole) < 1.0

    @property
    def min_loop_stable_rate(self) -> float | None:
        """1 / loop_max_stable_period (Hz): below it the exact sampled loop is unstable."""
        t = self.loop_max_stable_period
        return None if t is None else (0.0 if math.isinf(t) else 1.0 / t)

    @property
    def loop_stable(self) -> bool | None:
        """Whether the exact sampled loop (inductance included) is stable: radius < 1."""
        return None if self.loop_radius is None else self.loop_radius < 1.0


def sampling_report(
    gains: ArsmcGains | SmcGains,
    inertia: float,
    damping: float,
    period: float,
    plant: LinearPlant | None = None,
) -> SamplingReport:
    """All the bounds of ``gains`` on a plant (J, b) sampled at ``period``; with ``plant`` (the
    whole model) also the exact sampled loop's limit and radius, J_hat at its design value."""
    g = reaching_gain(gains)
    k_effort = gains.k if isinstance(gains, ArsmcGains) else gains.inertia * gains.k
    return SamplingReport(
        period=period,
        gain=g,
        max_stable_period=max_stable_period(inertia, g, damping),
        max_monotone_period=max_monotone_period(inertia, g, damping),
        euler_max_period=euler_max_period(inertia, g, damping),
        pole=sampled_pole(inertia, g, damping, period),
        chatter_band=sign_chatter_band(inertia, k_effort, period),
        loop_max_stable_period=None if plant is None else loop_max_stable_period(plant, gains),
        loop_radius=None if plant is None else loop_radius(plant, gains, period),
    )


def _check(inertia: float, gain: float, damping: float) -> None:
    if not (inertia > 0.0 and gain >= 0.0 and damping >= 0.0):
        raise ValueError(
            f"inertia = {inertia}, gain = {gain}, damping = {damping}: need J > 0, g >= 0, b >= 0"
        )


__all__ = [
    "LinearPlant",
    "SamplingReport",
    "euler_max_period",
    "linear_feedback",
    "loop_matrix",
    "loop_max_stable_period",
    "loop_radius",
    "max_monotone_period",
    "max_stable_period",
    "reaching_gain",
    "sampled_pole",
    "sampling_report",
    "sign_chatter_band",
]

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


@dataclass(frozen=True)
class SamplingReport:
    """The bounds of one law on one plant, for a period T (all times in s, rates in Hz)."""

    period: float
    gain: float
    max_stable_period: float
    max_monotone_period: float
    euler_max_period: float
    pole: float
    chatter_band: float

    @property
    def min_stable_rate(self) -> float:
        """1 / max_stable_period (Hz): below this rate the sampled s-loop diverges."""
        return 0.0 if math.isinf(self.max_stable_period) else 1.0 / self.max_stable_period

    @property
    def stable(self) -> bool:
        """Whether the sampled s-loop is stable at this period (|rho| < 1)."""
        return abs(self.pole) < 1.0


def sampling_report(
    gains: ArsmcGains | SmcGains, inertia: float, damping: float, period: float
) -> SamplingReport:
    """All the bounds of ``gains`` on a plant (J, b) sampled at ``period``."""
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
    )


def _check(inertia: float, gain: float, damping: float) -> None:
    if not (inertia > 0.0 and gain >= 0.0 and damping >= 0.0):
        raise ValueError(
            f"inertia = {inertia}, gain = {gain}, damping = {damping}: need J > 0, g >= 0, b >= 0"
        )


__all__ = [
    "SamplingReport",
    "euler_max_period",
    "max_monotone_period",
    "max_stable_period",
    "reaching_gain",
    "sampled_pole",
    "sampling_report",
    "sign_chatter_band",
]

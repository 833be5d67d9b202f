"""Adaptive robust sliding mode control with a projected inertia estimate (paper eqs 10-19).

``u = J_hat (theta_d'' - c e') - k_s s - k sw(s)`` (eq 15, with e' and not the theta' of the
paper's section 4.3) and ``J_hat' = -gamma s (theta_d'' - c e')`` (eq 18) with the projection
of eq 19. In discrete time each update first computes ``u`` with the current ``J_hat`` and then
advances ``J_hat`` by the backward rectangle ``dt * J_hat'`` over the interval just elapsed,
clipped to ``[J_min, J_max]``, so the estimate never leaves its bounds at any step. Two other
rules run beside it for the Fig 15 claim (``projection``): eq 19 as printed (stop integrating at
a bound, no clip: a discrete step can cross a bound) and no projection at all (eq 18 alone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.base import ControlLaw, GainError, Gains, Measurement, Reference, clamp
from controllers.smc import BOUNDARY_LAYERS, sliding_surface, switching, tracking_inputs

#: How J_hat is kept: eq 19 and a clip to the bounds (default), eq 19 as printed, or eq 18 alone.
PROJECTIONS = ("clip", "eq19", "none")


def projected_rate(rate: float, estimate: float, low: float, high: float) -> float:
    """Eq 19: zero the adaptation rate when it pushes an estimate at a bound further out."""
    if (estimate >= high and rate > 0.0) or (estimate <= low and rate < 0.0):
        return 0.0
    return rate


@dataclass(frozen=True)
class ArsmcGains(Gains):
    """Gains of :class:`Arsmc`; defaults are the paper's Fig 14 example.

    Attributes
    ----------
    c
        Sliding-surface slope in 1/s, > 0.
    k_s
        Proportional reaching gain in effort s/rad, >= 0 (paper: > 0).
    k
        Switching gain in effort units, >= 0; must exceed the disturbance bound.
    gamma
        Adaptation gain, >= 0 (0 freezes J_hat at its initial value).
    inertia_min, inertia_max
        J_min and J_max, ``0 < J_min <= J_max`` (effort s^2/rad).
    inertia_estimate_initial
        J_hat(0) in ``[J_min, J_max]``; ``None`` = ``(J_min + J_max)/2``.
    boundary_layer, boundary_width
        Switching function of u_s2 = -k sw(s): ``"sign"`` (the paper's eq 15), or the boundary
        layer ``"sat"`` (sat(s/phi), the reading of "with saturation" in Figs 17/18) or
        ``"tanh"``, with phi = boundary_width in rad/s, > 0; inside the layer the law is linear
        with gain k_s + k/phi (mind the sampled-data bound, controllers.sampling).
    u_min, u_max
        Output clamp, ``u_min < u_max`` (infinite allowed).
    projection
        How J_hat is bounded: ``"clip"`` (eq 19, then clipped to the bounds), ``"eq19"`` (eq 19 as
        printed: a step may cross a bound) or ``"none"`` (eq 18 alone, no bounds).
    """

    c: float = 15.0
    k_s: float = 15.0
    k: float = 6.01
    gamma: float = 200.0
    inertia_min: float = 0.5
    inertia_max: float = 1.5
    inertia_estimate_initial: float | None = None
    boundary_layer: str = "sign"
    boundary_width: float = 0.05
    u_min: float = -math.inf
    u_max: float = math.inf
    projection: str = "clip"

    def validate(self) -> None:
        """Raise :class:`GainError` naming the first parameter out of its range."""
        super().validate()
        self._positive("c")
        self._nonnegative("k_s")
        self._nonnegative("k")
        self._nonnegative("gamma")
        self._positive("inertia_min")
        self._positive("inertia_max")
        self._ordered("inertia_min", "inertia_max", strict=False)
        if self.inertia_estimate_initial is not None:
            j0 = self._real("inertia_estimate_initial")
            if not self.inertia_min <= j0 <= self.inertia_max:
                self._fail(
                    "inertia_estimate_initial",
                    j0,
                    f"must lie in [inertia_min, inertia_max] = "
                    f"[{self.inertia_min}, {self.inertia_max}]",
                )
        self._choice("boundary_layer", BOUNDARY_LAYERS)
        self._positive("boundary_width")
        self._ordered("u_min", "u_max")
        self._choice("projection", PROJECTIONS)

    @property
    def initial_estimate(self) -> float:
        """J_hat(0): the given value or the middle of ``[J_min, J_max]``."""
        if self.inertia_estimate_initial is not None:
            return float(self.inertia_estimate_initial)
        return 0.5 * (self.inertia_min + self.inertia_max)


class Arsmc(ControlLaw[ArsmcGains]):
    """Adaptive robust SMC (eqs 15, 18, 19) for ``J theta'' = u + d`` with unknown J.

    Signals: ``e``, ``e_dot``, ``s``, ``J_hat`` (the estimate used in this update's ``u``),
    ``J_hat_dot`` (projected rate applied after it), ``u_a = J_hat (theta_d'' - c e')``,
    ``u_s1 = -k_s s``, ``u_s2 = -k sw(s)``, ``u_unsat = u_a + u_s1 + u_s2`` and ``u`` (clamped).
    """

    SIGNALS = ("e", "e_dot", "s", "J_hat", "J_hat_dot", "u_a", "u_s1", "u_s2", "u_unsat", "u")
    GAINS = ArsmcGains

    def _reset_state(self) -> None:
        self._j_hat = self._gains.initial_estimate

    def _gains_changed(self, old: ArsmcGains) -> None:
        if self._gains.projection == "clip":
            self._j_hat = clamp(self._j_hat, self._gains.inertia_min, self._gains.inertia_max)

    @property
    def inertia_estimate(self) -> float:
        """J_hat as it stands now (after the last update's adaptation step)."""
        return self._j_hat

    def _inputs(self, measurement: Measurement, reference: Reference) -> tuple[float, ...]:
        return tracking_inputs(measurement, reference)

    def _snapshot(self) -> float:
        return self._j_hat  # the only state _step changes: a refused update restores it

    def _restore(self, snapshot: float) -> None:
        self._j_hat = snapshot

    def _step(
        self, dt: float, measurement: Measurement, reference: Reference
    ) -> tuple[float, tuple[float, ...]]:
        g = self._gains
        e, e_dot, s = sliding_surface(measurement, reference, g.c)
        w = reference.accel - g.c * e_dot
        j_hat = self._j_hat
        u_a = j_hat * w
        u_s1 = -g.k_s * s
        u_s2 = -g.k * switching(s, g.boundary_layer, g.boundary_width)
        u_unsat = u_a + u_s1 + u_s2
        u = clamp(u_unsat, g.u_min, g.u_max)
        rate = -g.gamma * s * w
        if g.projection != "none":
            rate = projected_rate(rate, j_hat, g.inertia_min, g.inertia_max)
        advanced = j_hat + dt * rate
        if g.projection != "clip":
            self._j_hat = advanced
        elif not math.isnan(advanced):  # an overflow to +-inf still clips to a bound
            self._j_hat = clamp(advanced, g.inertia_min, g.inertia_max)
        return u, (e, e_dot, s, j_hat, rate, u_a, u_s1, u_s2, u_unsat, u)


__all__ = ["PROJECTIONS", "Arsmc", "ArsmcGains", "GainError", "projected_rate"]

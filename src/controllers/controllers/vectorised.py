"""The PID and ARSMC laws on arrays: N gain sets updated at once, for batch runs.

:class:`PidArrays` is :class:`controllers.pid.Pid` and :class:`ArsmcArrays` is
:class:`controllers.arsmc.Arsmc` element-wise, with the same operations in the same order, so
set ``i`` gives the scalar law's numbers up to round-off (``np.exp`` and ``math.exp`` may differ
in the last bit); ``tests/test_vectorised_laws.py`` checks them equal.
A change to a scalar law must be made here too; that test fails until it is.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from controllers.arsmc import Arsmc, ArsmcGains
from controllers.base import GainError
from controllers.pid import Pid, PidGains


def clamp_arrays(value: np.ndarray, low: Any, high: Any) -> np.ndarray:
    """``clamp`` of :mod:`controllers.base` element-wise (same operations: max, then min)."""
    return np.minimum(np.maximum(value, low), high)


def gain_arrays(gains: Sequence[Any], options: Sequence[str]) -> dict[str, Any]:
    """The numeric gains of N sets as arrays; the string ``options`` must agree between sets."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(gains[0]):
        values = [getattr(g, f.name) for g in gains]
        if f.name in options:
            if any(v != values[0] for v in values):
                raise GainError(f"gain {f.name} differs between sets ({sorted(set(values))})")
            out[f.name] = values[0]
        elif all(v is not None for v in values):
            out[f.name] = np.array(values, dtype=float)
    return out


class PidArrays:
    """:class:`controllers.pid.Pid` on arrays (same operations, same order)."""

    SIGNALS = Pid.SIGNALS

    def __init__(self, gains: Sequence[PidGains]) -> None:
        self.g = gain_arrays(
            gains, ("derivative_on", "derivative_filter_start", "antiwindup", "feedback")
        )
        self.g["tt"] = np.array([g.effective_tracking_time_constant for g in gains])
        n = len(gains)
        self.i = clamp_arrays(np.zeros(n), self.g["i_min"], self.g["i_max"])
        self.e_prev = np.full(n, np.nan)
        self.y_prev = np.full(n, np.nan)
        self.e_dot = np.zeros(n)
        self.y_dot = np.zeros(n)
        self.excess = np.zeros(n)

    def inputs(self, theta, omega, tach, ref) -> tuple[np.ndarray, np.ndarray]:
        g = self.g
        if g["feedback"] == "tach_voltage":
            return g["tach_constant"] * ref[1], tach
        if g["feedback"] == "omega":
            return np.full_like(omega, ref[1]), omega
        return np.full_like(theta, ref[0]), theta

    def _filter(self, state, delta, dt):
        tau = self.g["derivative_time_constant"]
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.where(tau > 0.0, np.exp(-dt / np.where(tau > 0.0, tau, 1.0)), 0.0)
            return a * state + (1.0 - a) * delta / dt

    def step(self, dt, ok, theta, omega, tach, ref) -> dict[str, np.ndarray]:
        """One update of every set: ``dt`` (0 before a set's first update), ``ok`` the sets whose
        inputs are finite (the others keep their state), ``ref`` = (theta, omega, accel)."""
        g = self.g
        r, y = self.inputs(theta, omega, tach, ref)
        e = r - y
        pos = ok & (dt > 0.0)
        safe_dt = np.where(pos, dt, 1.0)
        self.e_dot = np.where(pos, self._filter(self.e_dot, e - self.e_prev, safe_dt), self.e_dot)
        self.y_dot = np.where(pos, self._filter(self.y_dot, y - self.y_prev, safe_dt), self.y_dot)
        if g["derivative_filter_start"] == "rest":  # the first sample: the filter from rest
            first = ok & (dt == 0.0) & np.isnan(self.e_prev)
            tau = np.where(first, g["derivative_time_constant"], 1.0)
            self.e_dot = np.where(first, e / tau, self.e_dot)
            self.y_dot = np.where(first, y / tau, self.y_dot)
        p = g["kp"] * e
        d = g["kd"] * (self.e_dot if g["derivative_on"] == "error" else -self.y_dot)
        candidate = self.i + g["ki"] * dt * e
        if g["antiwindup"] == "back_calculation":
            i_new = candidate + (1.0 - np.exp(-dt / g["tt"])) * self.excess
        elif g["antiwindup"] == "conditional":
            u_try = p + candidate + d
            pushing = ((u_try > g["u_max"]) & (e > 0.0)) | ((u_try < g["u_min"]) & (e < 0.0))
            i_new = np.where(pushing, self.i, candidate)
        else:
            i_new = candidate
        i = np.where(pos, clamp_arrays(i_new, g["i_min"], g["i_max"]), self.i)
        u_unsat = p + i + d
        u = clamp_arrays(u_unsat, g["u_min"], g["u_max"])
        self.i = np.where(ok, i, self.i)
        self.e_prev = np.where(ok, e, self.e_prev)
        self.y_prev = np.where(ok, y, self.y_prev)
        self.excess = np.where(ok, u - u_unsat, self.excess)
        return {
            "r": r, "y": y, "e": e, "e_dot": self.e_dot, "p": p, "i": i, "d": d,
            "u_unsat": u_unsat, "u": u,
        }  # fmt: skip

    def required(self, theta, omega, tach, ref) -> list[np.ndarray]:
        """The inputs that must be finite for an update (as ``Pid._inputs``)."""
        return list(self.inputs(theta, omega, tach, ref))


class ArsmcArrays:
    """:class:`controllers.arsmc.Arsmc` on arrays (same operations, same order)."""

    SIGNALS = Arsmc.SIGNALS

    def __init__(self, gains: Sequence[ArsmcGains]) -> None:
        self.g = gain_arrays(gains, ("boundary_layer", "projection"))
        self.j_hat = np.array([g.initial_estimate for g in gains])

    def _switching(self, s: np.ndarray) -> np.ndarray:
        layer = self.g["boundary_layer"]  # the cases of controllers.smc.switching
        if layer == "sign":
            return np.where(s == 0.0, 0.0, np.copysign(1.0, s))
        if layer == "sat":
            return clamp_arrays(s / self.g["boundary_width"], -1.0, 1.0)
        return np.tanh(s / self.g["boundary_width"])

    def step(self, dt, ok, theta, omega, tach, ref) -> dict[str, np.ndarray]:
        """One update of every set, as :meth:`PidArrays.step`."""
        g = self.g
        e = theta - ref[0]
        e_dot = omega - ref[1]
        s = g["c"] * e + e_dot
        w = ref[2] - g["c"] * e_dot
        j_hat = self.j_hat
        u_a = j_hat * w
        u_s1 = -g["k_s"] * s
        u_s2 = -g["k"] * self._switching(s)
        u_unsat = u_a + u_s1 + u_s2
        u = clamp_arrays(u_unsat, g["u_min"], g["u_max"])
        rate = -g["gamma"] * s * w
        lo, hi = g["inertia_min"], g["inertia_max"]
        if g["projection"] != "none":
            outward = ((j_hat >= hi) & (rate > 0.0)) | ((j_hat <= lo) & (rate < 0.0))
            rate = np.where(outward, 0.0, rate)
        advanced = j_hat + dt * rate
        if g["projection"] == "clip":
            keep = ~ok | np.isnan(advanced)
            self.j_hat = np.where(keep, j_hat, clamp_arrays(advanced, lo, hi))
        else:
            self.j_hat = np.where(~ok, j_hat, advanced)
        return {
            "e": e, "e_dot": e_dot, "s": s, "J_hat": j_hat, "J_hat_dot": rate, "u_a": u_a,
            "u_s1": u_s1, "u_s2": u_s2, "u_unsat": u_unsat, "u": u,
        }  # fmt: skip

    def required(self, theta, omega, tach, ref) -> list[np.ndarray]:
        """The inputs that must be finite for an update."""
        n = len(theta)
        return [theta, omega, *[np.full(n, v) for v in ref]]

"""Exact zero-order-hold stepping of the linear part, with Coulomb events located in each substep.

Over a step of length h with the input held, ``x(h) = Phi(h) x + Gamma(h) u`` is exact, where
``Phi`` and ``Gamma`` come from one matrix exponential of the augmented matrix ``[[A, B], [0, 0]]``
(precomputed per step size). Nonlinear resistor efforts enter as extra held inputs:

* Coulomb elements (``effort = level * sign(flow)``) are piecewise constant, hence exact while the
  flow keeps its sign. A sign change inside a substep is located by root finding on the exact
  solution; there the element either sticks (the flow is held at zero by projecting the dynamics
  onto ``flow = 0`` while the needed friction stays within ``level``) or slips the other way.
  Breakaway from sticking is located the same way. The result is exact up to the root-finding
  tolerance, as long as at most one event per element falls in a substep; a second one is handled
  at the next substep boundary, which bounds the extra error in the element's momentum state by
  ``level * |effort_gain| * h_sub``.
* Speed: per stick/slip mode the maps over 1..``substeps`` substeps and the rows giving every
  element's event function at every substep end are cached, so a period without an event costs
  one stacked product (the check) and one map, exactly as stepping the substeps one by one would
  give up to round-off. Between events off the substep grid the exact solution is a Taylor
  polynomial of the augmented exponential (when ``|M h_sub|_1 <= 1``, else ``expm``), so locating
  an event is root finding on a polynomial, not one ``expm`` per trial point.
* Other static laws are held at their value at the start of each substep (explicit, first order):
  the local error is bounded by ``0.5 * h_sub * |d effort / d flow| * |d flow / dt| * h_sub``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motor_sim import model_cache
from motor_sim.roots import brentq
from motor_sim.statespace import StateEquations

_ROOT_XTOL = 1e-15
# Taylor polynomials of exp(M tau) are used for |M tau|_1 <= 1, with terms up to r^K / K! < this.
_TAYLOR_TOL = 1e-18


def zoh_matrices(
    A: np.ndarray, B: np.ndarray, h: float, cache: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(Phi, Gamma)`` of the exact zero-order-hold discretisation over ``h`` seconds.

    ``cache``: take the exponential from :mod:`motor_sim.model_cache` (for the fixed step
    lengths of a plant, not for the one-off lengths of an event search).
    """
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = model_cache.zoh_exponential(M, h, lambda: _expm(M * h)) if cache else _expm(M * h)
    return E[:n, :n], E[:n, n:]


class _Modes(dict):
    """Per Coulomb element its mode (+1/-1 slipping that way, 0 stuck), with the modes of all
    elements as one tuple kept until a mode changes: a quiet period then reads it, not the
    dict, once per step."""

    def __init__(self) -> None:
        super().__init__()
        self.key: tuple[int, ...] | None = None

    def __setitem__(self, index: int, mode: int) -> None:
        super().__setitem__(index, mode)
        self.key = None

    def clear(self) -> None:
        super().clear()
        self.key = None


@dataclass
class _Coulomb:
    index: int
    level: float
    flow_state: np.ndarray
    flow_input: np.ndarray
    gain: np.ndarray
    gain_flow: float


class ExactStepper:
    """Advances state equations by ``period`` seconds with the inputs held, in ``substeps`` parts.

    Parameters
    ----------
    eqs
        The state equations to integrate.
    period
        Step length in seconds (> 0): the publish and control period.
    substeps
        Number of equal substeps per period used for the nonlinear elements (>= 1). Without
        nonlinear elements the step is exact whatever this value.
    """

    def __init__(
        self, eqs: StateEquations, period: float, substeps: int = 1, skip_quiet: bool = True
    ) -> None:
        if not period > 0.0 or not np.isfinite(period):
            raise ValueError(f"period: must be a finite number > 0 s, got {period!r}")
        if substeps < 1:
            raise ValueError(f"substeps: must be >= 1, got {substeps!r}")
        self.eqs = eqs
        self.period = float(period)
        n_nl = len(eqs.nonlinear)
        self.substeps = substeps if n_nl else 1
        self.h_sub = self.period / self.substeps
        G = (
            np.column_stack([r.effort_gain for r in eqs.nonlinear])
            if n_nl
            else np.zeros((eqs.n_states, 0))
        )
        self._B_all = np.hstack([eqs.B, G])
        self._phi, self._gamma = zoh_matrices(eqs.A, self._B_all, self.h_sub, cache=True)
        self._full_substep = {frozenset(): (self._phi, self._gamma)}
        # A Coulomb element of level zero exerts no effort at all: leave it out.
        self._coulomb = [
            _Coulomb(
                i,
                float(r.coulomb_level),
                r.flow_state,
                r.flow_input,
                r.effort_gain,
                float(r.flow_state @ r.effort_gain),
            )
            for i, r in enumerate(eqs.nonlinear)
            if r.coulomb_level is not None and r.coulomb_level > 0.0
        ]
        self._n_inputs = len(eqs.input_names)
        self._other = [i for i, r in enumerate(eqs.nonlinear) if r.coulomb_level is None]
        self._projected: dict[frozenset[int], tuple[np.ndarray, np.ndarray]] = {}
        # Without an active nonlinear element (no law, or Coulomb levels of zero) the system is
        # linear: one exact map over the whole period, whatever the substeps.
        self._linear = not self._coulomb and not self._other
        gain = eqs.output_nonlinear_gain
        #: Whether the outputs are ``C x + D u`` (no nonlinear effort reaches them): then the
        #: product that steps a period can give them at the new state too (:meth:`step_outputs`).
        self.linear_outputs = not n_nl or gain is None or not np.any(gain)
        if self._linear:
            phi, gamma = zoh_matrices(eqs.A, eqs.B, self.period, cache=True)
            rows = [np.hstack([phi, gamma])]
            if self.linear_outputs:
                rows.append(np.hstack([eqs.C @ phi, eqs.C @ gamma + eqs.D]))
            self._period_map = np.vstack(rows)
        # Per Coulomb element: +1 or -1 while slipping in that direction, 0 while stuck.
        self.mode = _Modes()
        self.events = 0
        self._skip_quiet = skip_quiet and bool(self._coulomb) and not self._other
        self._quiet: dict[frozenset[int], tuple] = {}
        self._period_maps: dict[tuple[int, ...], tuple] = {}
        self._coulomb_indices = tuple(c.index for c in self._coulomb)
        self._augmented: dict[frozenset[int], tuple[np.ndarray, bool]] = {}

    def reset(self) -> None:
        """Forget the stick/slip modes (call when the state is set from outside)."""
        self.mode.clear()
        self.events = 0

    # -- linear pieces --------------------------------------------------------------------------
    def _flow(self, c: _Coulomb, x: np.ndarray, u: np.ndarray) -> float:
        return float(c.flow_state @ x + c.flow_input @ u)

    def _dynamics(self, stuck: frozenset[int]) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` with the flows of the ``stuck`` elements held at zero by their friction.

        The projector ``P = I - G (F G)^-1 F`` removes the friction direction, so the (unknown)
        sticking friction drops out of the dynamics.
        """
        if not stuck:
            return self.eqs.A, self._B_all
        if stuck not in self._projected:
            cs = [c for c in self._coulomb if c.index in stuck]
            F = np.vstack([c.flow_state for c in cs])
            Gs = np.column_stack([c.gain for c in cs])
            P = np.eye(self.eqs.n_states) - Gs @ np.linalg.solve(F @ Gs, F)
            # P's entries are O(1); what is left of a cancelled entry is round-off, and would
            # let a stuck shaft creep. Clear it.
            P[np.abs(P) < 1e-12] = 0.0
            self._projected[stuck] = (P @ self.eqs.A, P @ self._B_all)
        return self._projected[stuck]

    def _advance(self, x: np.ndarray, v: np.ndarray, h: float, stuck: frozenset[int]) -> np.ndarray:
        """Exact solution after ``h`` s from ``x`` with the extended input ``v`` held."""
        if h == self.h_sub:
            if stuck not in self._full_substep:
                self._full_substep[stuck] = zoh_matrices(*self._dynamics(stuck), h, cache=True)
            phi, gamma = self._full_substep[stuck]
            return phi @ x + gamma @ v
        return self._propagator(x, v, stuck)(h)

    def _propagator(self, x: np.ndarray, v: np.ndarray, stuck: frozenset[int]):
        """``tau -> x(tau)`` for ``0 <= tau <= h_sub``: the exact solution from ``x``, ``v`` held.

        With ``|M h_sub|_1 <= 1`` (M the augmented matrix) it is the Taylor polynomial of
        ``exp(M tau) [x; v]`` to round-off, built once per start point, else ``expm`` per call.
        """
        if stuck not in self._augmented:
            A, B = self._dynamics(stuck)
            n, m = B.shape
            M = np.zeros((n + m, n + m))
            M[:n, :n] = A
            M[:n, n:] = B
            r = float(np.abs(M).sum(axis=0).max()) * self.h_sub
            self._augmented[stuck] = (M, _taylor_terms(r) if r <= 1.0 else 0)
        M, n_terms = self._augmented[stuck]
        if not n_terms:
            return lambda tau: _expm_advance(self._dynamics(stuck), x, v, tau)
        n = len(x)
        z = np.concatenate([x, v])
        terms = np.empty((n_terms, n))
        for k in range(n_terms):
            terms[k] = z[:n]
            z = (M @ z) / (k + 1)
        coefficients = terms[::-1]

        def at(tau: float) -> np.ndarray:
            out = coefficients[0].copy()
            for c in coefficients[1:]:
                out *= tau
                out += c
            return out

        return at

    def _hold_stuck(self, x: np.ndarray, u: np.ndarray, stuck: frozenset[int]) -> np.ndarray:
        """Remove the round-off flow the projected dynamics leave in stuck elements (exactly 0)."""
        for c in self._coulomb:
            if c.index in stuck:
                x = x - c.gain * (self._flow(c, x, u) / c.gain_flow)
        return x

    def _needed_friction(self, c: _Coulomb, x: np.ndarray, v: np.ndarray) -> float:
        """Effort of element ``c`` that keeps its flow rate at zero (the sticking friction)."""
        v_free = v.copy()
        v_free[self._n_inputs + c.index] = 0.0
        drive = float(c.flow_state @ (self.eqs.A @ x + self._B_all @ v_free))
        return -drive / c.gain_flow

    # -- one substep -----------------------------------------------------------------------------
    def _extended_input(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Inputs followed by the held nonlinear efforts (zero for stuck Coulomb elements)."""
        v = np.concatenate([u, np.zeros(len(self.eqs.nonlinear))])
        for i in self._other:
            nl = self.eqs.nonlinear[i]
            v[self._n_inputs + i] = float(nl.law(np.asarray(nl.flow_state @ x + nl.flow_input @ u)))
        for c in self._coulomb:
            v[self._n_inputs + c.index] = c.level * self.mode[c.index]
        return v

    def _settle(self, c: _Coulomb, x: np.ndarray, u: np.ndarray) -> int:
        """Mode of an element whose flow is zero: stuck if friction can hold it, else slipping."""
        v = self._extended_input(x, u)
        needed = self._needed_friction(c, x, v)
        return 0 if abs(needed) <= c.level else int(np.sign(needed))

    def _first_event(self, x0, v, x_end, h, stuck):
        """Earliest flow reversal (slipping element) or breakaway (stuck element) in ``(0, h]``."""
        best = None
        at = self._propagator(x0, v, stuck)
        for c in self._coulomb:
            direction = self.mode[c.index]
            if direction == 0:

                def f(tau: float, c: _Coulomb = c) -> float:
                    return c.level - abs(self._needed_friction(c, at(tau), v))
            else:

                def f(tau: float, c: _Coulomb = c, d: int = direction) -> float:
                    return d * self._flow(c, at(tau), v[: self._n_inputs])

            f_end = f(h)
            if f_end >= 0.0:
                continue
            lo = 0.0
            if f(lo) <= 0.0:
                lo = h * 1e-9
                if f(lo) <= 0.0:
                    tau = 0.0
                    if best is None or tau < best[0]:
                        best = (tau, c)
                    continue
            tau = brentq(f, lo, h, xtol=_ROOT_XTOL * h)
            if best is None or tau < best[0]:
                best = (tau, c)
        return best

    def _breakaway_direction(
        self, c: _Coulomb, x: np.ndarray, v: np.ndarray, h: float, stuck: frozenset[int]
    ) -> int:
        """Direction of slip at breakaway: that of the friction needed just after the event."""
        needed = self._needed_friction(c, x, v)
        if needed == 0.0 and h > 0.0:
            needed = self._needed_friction(c, self._advance(x, v, h * 1e-9, stuck), v)
        return int(np.sign(needed)) or 1

    def _substep(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        remaining = self.h_sub
        for _ in range(4 * len(self._coulomb) + 2):
            v = self._extended_input(x, u)
            stuck = frozenset(i for i, m in self.mode.items() if m == 0)
            x_end = self._hold_stuck(self._advance(x, v, remaining, stuck), u, stuck)
            event = self._first_event(x, v, x_end, remaining, stuck) if self._coulomb else None
            if event is None:
                return x_end
            tau, c = event
            self.events += 1
            x = self._advance(x, v, tau, stuck) if tau > 0.0 else x
            if self.mode[c.index] != 0:
                # The flow reached zero: remove round-off, then decide between stick and slip.
                x = x - c.gain * (self._flow(c, x, u) / c.gain_flow)
                self.mode[c.index] = 0
                self.mode[c.index] = self._settle(c, x, u)
            else:
                self.mode[c.index] = self._breakaway_direction(c, x, v, remaining - tau, stuck)
            remaining -= tau
            if remaining <= 0.0:
                return x
        v = self._extended_input(x, u)
        return self._advance(x, v, remaining, frozenset(i for i, m in self.mode.items() if m == 0))

    # -- public ----------------------------------------------------------------------------------
    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State after one period from ``x`` with the input vector ``u`` held over the period."""
        return self.step_outputs(x, u)[0]

    def step_outputs(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, list[float] | None]:
        """:meth:`step`, and the outputs ``C x' + D u`` at the new state ``x'`` where the one
        product that steps the period gives them: a linear model, or a period of a Coulomb
        model without an event or a stuck element (else None: compute them from ``x'``)."""
        if self._linear:
            out = self._period_map @ np.concatenate((x, u))
            n = len(x)
            return out[:n], (out[n:].tolist() if self.linear_outputs else None)
        key = self.mode.key
        if key is None and len(self.mode) < len(self._coulomb):
            for c in self._coulomb:
                if c.index not in self.mode:
                    flow = self._flow(c, x, u)
                    self.mode[c.index] = int(np.sign(flow)) if flow != 0.0 else 0
        if 0 in (key if key is not None else self.mode.values()):
            for c in self._coulomb:
                if self.mode[c.index] == 0 and self._flow(c, x, u) == 0.0:
                    self.mode[c.index] = self._settle(c, x, u)
        if self._skip_quiet:
            quiet = self._quiet_period(x, u)
            if quiet is not None:
                return quiet
        else:
            for _ in range(self.substeps):
                x = self._substep(x, u)
            return x, None
        left = self.substeps
        while left:
            quiet = self._quiet_substeps(x, u, left)
            if quiet:
                x = self._advance_quiet(x, u, quiet)
                left -= quiet
            if left:
                x = self._substep(x, u)
                left -= 1
        return x, None

    # -- runs of substeps without an event -------------------------------------------------------
    def _quiet_period(
        self, x: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, list[float] | None] | None:
        """The state after a period without any event (and its outputs, without a stuck
        element), or None if one falls in it.

        Per mode (each element's direction, 0 = stuck) the check is ``lower <= R_x x + R_u u + r
        <= upper`` at every substep end, and the step ``Phi x + Gamma_u u + g``: the held
        efforts of the mode are folded into the constants, and the outputs are ``C`` of that.
        """
        key = self.mode.key
        if key is None:
            key = self.mode.key = tuple(map(self.mode.__getitem__, self._coulomb_indices))
        maps = self._period_maps.get(key)
        if maps is None:
            maps = self._period_maps[key] = self._build_period_maps(key)
        stacked, offset, n_checks, hold = maps
        out = stacked @ np.concatenate((x, u)) + offset
        if min(out.tolist()[:n_checks]) < 0.0:
            return None
        n = len(x)
        x = out[n_checks : n_checks + n]
        if not hold:
            return x, (out[n_checks + n :].tolist() if self.linear_outputs else None)
        for gain, flow_x, flow_u in hold:
            x = x - gain * (flow_x @ x + flow_u @ u)
        return x, None

    def _build_period_maps(self, key: tuple[int, ...]) -> tuple:
        """The constants of :meth:`_quiet_period` for one mode."""
        stuck = frozenset(c.index for c, d in zip(self._coulomb, key, strict=True) if d == 0)
        phis, gammas, rx, rv = self._quiet_maps(stuck)
        m = self._n_inputs
        efforts = np.zeros(len(self.eqs.nonlinear))
        for c, d in zip(self._coulomb, key, strict=True):
            efforts[c.index] = c.level * d
        n_sub = self.substeps
        lower = np.concatenate(
            [
                np.full(n_sub, -c.level if d == 0 else (0.0 if d > 0 else -np.inf))
                for c, d in zip(self._coulomb, key, strict=True)
            ]
        )
        upper = np.concatenate(
            [
                np.full(n_sub, c.level if d == 0 else (np.inf if d > 0 else 0.0))
                for c, d in zip(self._coulomb, key, strict=True)
            ]
        )
        hold = [
            (c.gain, c.flow_state / c.gain_flow, c.flow_input / c.gain_flow)
            for c in self._coulomb
            if c.index in stuck
        ]
        gamma = gammas[n_sub]
        # One product gives the checks (values >= lower, -values >= -upper), the next state
        # and, without a stuck element to hold afterwards, the outputs C x' + D u there.
        finite = np.isfinite(upper)
        step_rows = np.hstack([phis[n_sub], gamma[:, :m]])
        step_offset = gamma[:, m:] @ efforts
        rows = [np.hstack([rx, rv[:, :m]]), -np.hstack([rx, rv[:, :m]])[finite], step_rows]
        r0 = rv[:, m:] @ efforts
        # The bounds are folded into the offsets: a period is quiet when every check is >= 0.
        offsets = [r0 - lower, upper[finite] - r0[finite], step_offset]
        if not hold and self.linear_outputs:
            C, D = self.eqs.C, self.eqs.D
            rows.append(C @ step_rows + np.hstack([np.zeros_like(C), D]))
            offsets.append(C @ step_offset)
        stacked, offset = np.vstack(rows), np.concatenate(offsets)
        return stacked, offset, len(lower) + int(finite.sum()), hold

    def _quiet_maps(self, stuck: frozenset[int]) -> tuple:
        """Per stuck set: maps over 1..substeps substeps and the event rows at every substep end.

        Row ``(c, j)`` gives element ``c``'s flow (slipping) or needed friction (stuck) after
        ``j + 1`` substeps as ``Rx @ x + Rv @ v``: linear in the start state and held inputs.
        """
        if stuck not in self._quiet:
            A, B = self._dynamics(stuck)
            phi, gamma = self._full_substep.get(stuck) or zoh_matrices(A, B, self.h_sub, cache=True)
            self._full_substep[stuck] = (phi, gamma)
            n, m = B.shape
            phis, gammas = [np.eye(n)], [np.zeros((n, m))]
            for _ in range(self.substeps):
                phis.append(phi @ phis[-1])
                gammas.append(phi @ gammas[-1] + gamma)
            rows_x, rows_v = [], []
            for c in self._coulomb:
                if c.index in stuck:
                    # needed = -(F (A x + B_all v_free)) / gain_flow, with x = x(t_j).
                    fa = -(c.flow_state @ self.eqs.A) / c.gain_flow
                    fb = -(c.flow_state @ self._B_all) / c.gain_flow
                    fb = fb.copy()
                    fb[self._n_inputs + c.index] = 0.0
                else:
                    fa = c.flow_state
                    fb = np.concatenate([c.flow_input, np.zeros(m - self._n_inputs)])
                for j in range(1, self.substeps + 1):
                    rows_x.append(fa @ phis[j])
                    rows_v.append(fa @ gammas[j] + fb)
            k = len(self._coulomb)
            self._quiet[stuck] = (
                phis,
                gammas,
                np.array(rows_x).reshape(k * self.substeps, n),
                np.array(rows_v).reshape(k * self.substeps, m),
            )
        return self._quiet[stuck]

    def _quiet_substeps(self, x: np.ndarray, u: np.ndarray, left: int) -> int:
        """How many of the next ``left`` substeps end without any element's event."""
        stuck = frozenset(i for i, m in self.mode.items() if m == 0)
        _, _, rx, rv = self._quiet_maps(stuck)
        values = (rx @ x + rv @ self._extended_input(x, u)).reshape(len(self._coulomb), -1)
        first = left
        for row, c in zip(values, self._coulomb, strict=True):
            d = self.mode[c.index]
            g = c.level - np.abs(row[:left]) if d == 0 else d * row[:left]
            bad = np.flatnonzero(g < 0.0)
            if bad.size:
                first = min(first, int(bad[0]))
        return first

    def _advance_quiet(self, x: np.ndarray, u: np.ndarray, count: int) -> np.ndarray:
        """State after ``count`` substeps without an event: one cached map."""
        stuck = frozenset(i for i, m in self.mode.items() if m == 0)
        phis, gammas, _, _ = self._quiet_maps(stuck)
        v = self._extended_input(x, u)
        return self._hold_stuck(phis[count] @ x + gammas[count] @ v, u, stuck)


def _expm_advance(dynamics: tuple[np.ndarray, np.ndarray], x, v, tau: float) -> np.ndarray:
    """Exact solution after ``tau`` s by one matrix exponential (large ``|M h|`` only)."""
    phi, gamma = zoh_matrices(*dynamics, tau)
    return phi @ x + gamma @ v


def _taylor_terms(r: float) -> int:
    """Number of Taylor terms of ``exp(M tau)`` for ``|M tau| <= r <= 1`` to reach the tolerance."""
    k, term = 1, 1.0
    while term > _TAYLOR_TOL:
        term *= r / k
        k += 1
    return max(k, 2)


def _expm(M: np.ndarray) -> np.ndarray:
    """scipy's matrix exponential, imported here: 0.3-0.8 s a cached plant does not need."""
    from scipy.linalg import expm

    return expm(M)

"""Brent's bracketing root finder in plain Python, step for step as ``scipy.optimize.brentq``.

The Coulomb event search needs one scalar root per event; importing ``scipy.optimize`` for it
costs ~0.5 s of CPU at every start of a friction run, longer than the whole 20 s loop. This is
Brent's method (inverse quadratic extrapolation, secant, bisection fallback) with scipy's
defaults and arithmetic in the same order, so it returns the same float as scipy's C code;
``tests/test_roots.py`` checks equality against scipy on the event functions and others.
"""

from __future__ import annotations

import math
from collections.abc import Callable

#: scipy's default relative tolerance (4 machine epsilons) and iteration limit.
RTOL = 4 * 2.220446049250313e-16
MAXITER = 100


class RootError(ArithmeticError):
    """The interval does not bracket a root, or the search did not converge."""


def brentq(
    f: Callable[[float], float], a: float, b: float, xtol: float = 2e-12,
    rtol: float = RTOL, maxiter: int = MAXITER,
) -> float:  # fmt: skip
    """A root of ``f`` in ``[a, b]`` (``f(a)`` and ``f(b)`` of opposite signs), to within
    ``xtol + rtol |x|``; the same value ``scipy.optimize.brentq(f, a, b, xtol, rtol)`` gives."""
    if xtol <= 0.0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    x_prev, x = float(a), float(b)
    f_prev, fx = float(f(x_prev)), float(f(x))
    if math.isnan(f_prev) or math.isnan(fx):
        raise RootError("f is NaN at an end of the interval")
    if f_prev * fx > 0.0:
        raise RootError(f"f({a!r}) and f({b!r}) have the same sign")
    if f_prev == 0.0:
        return x_prev
    if fx == 0.0:
        return x
    # x_blk is the other end of the bracket; step / step_old the last two steps taken.
    x_blk = f_blk = step_old = step = 0.0
    for _ in range(maxiter):
        if f_prev != 0.0 and fx != 0.0 and math.copysign(1.0, f_prev) != math.copysign(1.0, fx):
            x_blk, f_blk = x_prev, f_prev
            step_old = step = x - x_prev
        if abs(f_blk) < abs(fx):
            # Keep the best estimate in x: swap it with the bracket end.
            x_prev, x, x_blk = x, x_blk, x
            f_prev, fx, f_blk = fx, f_blk, fx
        tol = (xtol + rtol * abs(x)) / 2
        half = (x_blk - x) / 2
        if fx == 0.0 or abs(half) < tol:
            return x
        if abs(step_old) > tol and abs(fx) < abs(f_prev):
            try:
                if x_prev == x_blk:
                    trial = -fx * (x - x_prev) / (fx - f_prev)  # secant
                else:
                    d_prev = (f_prev - fx) / (x_prev - x)
                    d_blk = (f_blk - fx) / (x_blk - x)
                    trial = (
                        -fx
                        * (f_blk * d_blk - f_prev * d_prev)
                        / (d_blk * d_prev * (f_blk - f_prev))
                    )
            except ZeroDivisionError:
                # A denominator underflowed to 0 (tiny f values: a Coulomb level of 1e-195 N m).
                # C gives inf or NaN there, which fails the test below: bisect, as scipy does.
                trial = math.inf
            if 2 * abs(trial) < min(abs(step_old), 3 * abs(half) - tol):
                step_old, step = step, trial
            else:
                step_old = step = half
        else:
            step_old = step = half
        x_prev, f_prev = x, fx
        x += step if abs(step) > tol else (tol if half > 0 else -tol)
        fx = float(f(x))
        if math.isnan(fx):
            raise RootError(f"f is NaN at {x!r}")
    raise RootError(f"no convergence in {maxiter} iterations (last x = {x!r})")

"""Why the sampled op-amp PID and the block PID differ at 1 kHz: the three sampling choices, each
measured alone in the Fig 10 loop (pure numpy and python-control, no ROS, no project stepper).

The continuous controller is the same, ``u = k_p e + k_i/s e + k_d s/(T_f s + 1) e``; a sampled
version picks three things:

* the derivative filter's state at the first sample: ``charged`` to e(0) (no kick, the block
  ``pid_controller``) or at ``rest`` (the kick ``k_d e(0)/T_f`` of a continuous PID switched on);
* the integral rule: ``backward`` rectangles ``i_k = i_{k-1} + T e_k`` (pid_controller) or
  ``forward`` ``i_k = i_{k-1} + T e_{k-1}`` (the zero-order-hold c2d of 1/s, the op-amp node);
* the derivative's hold: ``foh`` (exact for an input linear between samples, pid_controller) or
  ``zoh`` (input held, the op-amp node's c2d); at T = T_f ZOH passes the full ``k_d de/T_f`` where
  FOH passes ``(1 - exp(-1))`` of it.

The plant is the hand-written ODE of the motor (``motor_sim.ode``, not the bond graph), stepped
exactly (scipy's ZOH c2d), the tach unity-scaled by its constant as in Fig 9.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

#: The rules of the block pid_controller and of the op-amp bond-graph node (zero-order hold).
BLOCK = ("charged", "backward", "foh")
OPAMP_NODE = ("rest", "forward", "zoh")
#: Fig 10's fixed gains: k_p, k_d (V s/V), T_f (s).
KP, KD, TF = 1.0, 0.01, 1e-3


@dataclass(frozen=True)
class Rules:
    """One sampled PID: filter start, integral rule, derivative hold."""

    start: str
    integral: str
    derivative: str


def plant_matrices(values: Mapping[str, float], period: float) -> tuple[np.ndarray, ...]:
    """Exact ZOH (Phi, Gamma, c_omega) of the motor ODE from the voltage to omega."""
    from scipy.signal import cont2discrete

    from motor_sim.ode import dc_motor_ode

    m = dc_motor_ode(values)
    c = m.C[[m.output_index("omega")], :]
    phi, gamma, *_ = cont2discrete((m.A, m.B[:, [0]], c, np.zeros((1, 1))), period, method="zoh")
    return phi, gamma[:, 0], c[0]


def step_response(
    values: Mapping[str, float], ki: float, period: float, rules: Rules, duration: float = 0.3
) -> np.ndarray:
    """omega (rad/s) at each sample of the 1 rad/s step with ``rules``' sampled PID."""
    phi, gamma, c = plant_matrices(values, period)
    kt = values["tach_constant"]
    a = math.exp(-period / TF)
    x = np.zeros(len(phi))
    i = z = 0.0  # integral; derivative state (the low-pass state for zoh, e' for foh)
    e_prev = 0.0
    out = np.empty(round(duration / period) + 1)
    for k in range(len(out)):
        w = float(c @ x)
        out[k] = w
        e = kt * 1.0 - kt * w
        if k == 0:
            if rules.derivative == "zoh":
                z = 0.0 if rules.start == "rest" else e  # low-pass state: at rest or at e(0)
            else:
                z = e / TF if rules.start == "rest" else 0.0  # e' itself
        else:
            i += ki * period * (e if rules.integral == "backward" else e_prev)
            if rules.derivative == "zoh":
                z = a * z + (1.0 - a) * e_prev
            else:
                z = a * z + (1.0 - a) * (e - e_prev) / period
        d = KD * ((e - z) / TF if rules.derivative == "zoh" else z)
        u = KP * e + i + d
        x = phi @ x + gamma * u
        e_prev = e
    return out


def overshoot(omega: np.ndarray) -> float:
    """Overshoot of the unit step in % (peak above 1 rad/s)."""
    return max(0.0, 100.0 * (float(np.max(omega)) - 1.0))


def continuous_overshoot(values: Mapping[str, float], ki: float) -> float:
    """Overshoot (%) of the continuous Fig 10 loop from rest, python-control on the motor ODE."""
    import control

    from motor_sim.ode import dc_motor_ode

    m = dc_motor_ode(values)
    plant = control.ss(m.A, m.B[:, [0]], m.C[[m.output_index("omega")], :], 0)
    s = control.tf("s")
    pid = KP + ki / s + KD * s / (TF * s + 1)
    kt = values["tach_constant"]
    loop = control.feedback(pid * kt * plant, 1) * (1 / kt)  # omega per rad/s of reference
    t = np.linspace(0.0, 0.3, 60_001)
    _, y = control.step_response(loop * kt, t)
    return max(0.0, 100.0 * (float(np.max(y)) - 1.0))


def breakdown(values: Mapping[str, float], ki: float, period: float) -> list[dict[str, object]]:
    """Rows: the block PID, each cause alone (one rule switched to the node's), the op-amp node."""
    block = Rules(*BLOCK)
    reference = step_response(values, ki, period, block)
    cases = {
        "block pid_controller (charged, backward, foh)": block,
        "derivative kick alone (rest)": Rules("rest", block.integral, block.derivative),
        "integral rule alone (forward)": Rules(block.start, "forward", block.derivative),
        "derivative hold alone (zoh)": Rules(block.start, block.integral, "zoh"),
        "op-amp node (rest, forward, zoh)": Rules(*OPAMP_NODE),
    }
    rows = []
    for label, rules in cases.items():
        w = step_response(values, ki, period, rules)
        rows.append(
            {
                "case": label,
                "overshoot [%]": overshoot(w),
                "max |omega - omega_block| [rad/s]": float(np.max(np.abs(w - reference))),
            }
        )
    return rows


__all__ = [
    "BLOCK",
    "OPAMP_NODE",
    "Rules",
    "breakdown",
    "continuous_overshoot",
    "overshoot",
    "step_response",
]

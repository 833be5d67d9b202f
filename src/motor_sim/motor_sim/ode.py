"""Hand-written ODEs of the paper's plants, independent of the bond graph derivation.

They exist to check the bond graph (both descriptions must give the same simulation) and to serve
as the "ODE method" side of the paper's comparison. States are physical: current ``i`` (A),
output-shaft speed ``omega`` (rad/s) and angle ``theta`` (rad).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from motor_sim.statespace import NonlinearResistor, StateEquations

DC_MOTOR_OUTPUTS = ("theta", "omega", "current", "tach_voltage", "torque")


def _coulomb(level: float) -> object:
    return lambda flow: level * np.sign(flow)


def dc_motor_ode(p: Mapping[str, float]) -> StateEquations:
    """Geared DC motor, eqs (1)-(2) read physically, in (i, omega, theta) at the output shaft.

    ``L i' = V - R i - k n omega`` and
    ``(eta n^2 J_m + J_L) omega' = eta n k i - (eta n^2 B_m + B_L) omega - T_L - F_c sign(omega)``.
    The gear passes ``eta`` times the torque the rotor delivers (``k i`` less the rotor's own
    inertia and friction torques), so the rotor terms are reflected with ``eta n^2``.
    """
    R, L, k = p["armature_resistance"], p["armature_inductance"], p["torque_constant"]
    n, eta = p["gear_ratio"], p["gear_efficiency"]
    J = eta * n * n * p["rotor_inertia"] + p["load_inertia"]
    B = eta * n * n * p["rotor_viscous_friction"] + p["load_viscous_friction"]
    k_t = p["tach_constant"]
    A = np.array([[-R / L, -k * n / L, 0.0], [eta * n * k / J, -B / J, 0.0], [0.0, 1.0, 0.0]])
    Bm = np.array([[1.0 / L, 0.0], [0.0, -1.0 / J], [0.0, 0.0]])
    C = np.array(
        [
            [0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, k_t, 0.0],
            [eta * n * k, 0.0, 0.0],
        ]
    )
    friction = NonlinearResistor(
        name="load_coulomb_friction",
        law=_coulomb(p["load_coulomb_friction"]),
        flow_state=np.array([0.0, 1.0, 0.0]),
        flow_input=np.zeros(2),
        effort_gain=np.array([0.0, -1.0 / J, 0.0]),
        coulomb_level=p["load_coulomb_friction"],
    )
    return StateEquations(
        state_names=("current", "omega", "theta"),
        input_names=("voltage", "load_torque"),
        output_names=DC_MOTOR_OUTPUTS,
        A=A,
        B=Bm,
        C=C,
        D=np.zeros((5, 2)),
        nonlinear=(friction,) if p["load_coulomb_friction"] > 0.0 else (),
        input_defaults={"voltage": 0.0, "load_torque": 0.0},
    )


def inertia_ode(p: Mapping[str, float]) -> StateEquations:
    """The general model of section 4.1: ``J theta'' = u - b theta' - F_c sign(theta') - T_L``."""
    J, b, fc = p["inertia"], p["viscous_friction"], p["coulomb_friction"]
    friction = NonlinearResistor(
        name="coulomb_friction",
        law=_coulomb(fc),
        flow_state=np.array([1.0, 0.0]),
        flow_input=np.zeros(2),
        effort_gain=np.array([-1.0 / J, 0.0]),
        coulomb_level=fc,
    )
    return StateEquations(
        state_names=("omega", "theta"),
        input_names=("voltage", "load_torque"),
        output_names=("theta", "omega", "torque"),
        A=np.array([[-b / J, 0.0], [1.0, 0.0]]),
        B=np.array([[1.0 / J, -1.0 / J], [0.0, 0.0]]),
        C=np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]]),
        D=np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]),
        nonlinear=(friction,) if fc > 0.0 else (),
        input_defaults={"voltage": 0.0, "load_torque": 0.0},
    )

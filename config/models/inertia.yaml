# The paper's section 4.1 "general" model J theta'' = u - F, F = b theta' + F_c sign(theta').
# Format: docs/bond_graph.md. All values SI.
name: inertia
description: >-
  A single inertia driven by a torque u (input named 'voltage' so the plant drives every model
  alike) against viscous and Coulomb friction and a load torque.

parameters:
  inertia:
    {value: 1.0, unit: kg m^2, description: "Moment of inertia J",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  viscous_friction:
    {value: 0.5, unit: N m s/rad, description: "Viscous friction coefficient", min: 0.0, max: 1.0e6}
  coulomb_friction:
    {value: 1.5, unit: N m, description: "Coulomb friction level", min: 0.0, max: 1.0e6}

elements:
  u: {type: Se, role: command, input: voltage, value: 0.0, description: "Drive torque u"}
  j: {type: "1", description: "Shaft speed"}
  J: {type: I, parameter: inertia}
  b: {type: R, parameter: viscous_friction}
  F_c: {type: R, law: coulomb, parameter: coulomb_friction}
  T_L: {type: Se, role: load_torque, input: load_torque, value: 0.0,
        description: "Load torque opposing positive rotation"}

bonds:
  - {from: u, to: j}
  - {from: j, to: J}
  - {from: j, to: b}
  - {from: j, to: F_c}
  - {from: j, to: T_L}

outputs:
  theta: {integral_of_flow: j, unit: rad, description: "Shaft angle"}
  omega: {flow: j, unit: rad/s, description: "Shaft speed"}
  torque: {effort: u, unit: N m, description: "Drive torque (= u)"}

layout:
  u: [0.0, 0.0]
  j: [1.6, 0.0]
  J: [1.6, 1.3]
  b: [3.0, 0.9]
  F_c: [3.0, -0.9]
  T_L: [1.6, -1.3]

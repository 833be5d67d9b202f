# Geared DC motor of the paper's Fig. 3 (Maxon A-max 26 110961 + gear 110396), with a load
# and a tachogenerator. Format: docs/bond_graph.md. All values SI.
name: dc_motor
description: >-
  Armature circuit (R_a, L_a) driven by V_a, gyrator to the rotor (J_m, B_m), gearbox TF to the
  output shaft (J_L, B_L, Coulomb friction F_c, load torque T_L) and a tachogenerator GY on the
  output shaft that feeds an open-circuit port.

parameters:
  armature_resistance:
    {value: 3.13, unit: ohm, description: "Terminal resistance R_a",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  armature_inductance:
    {value: 0.333e-3, unit: H, description: "Terminal inductance L_a",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  torque_constant:
    {value: 16.8e-3, unit: N m/A, description: "Torque constant k (= back-EMF constant, V s/rad)",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  rotor_inertia:
    {value: 13.2e-7, unit: kg m^2, description: "Rotor inertia J_m",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  rotor_viscous_friction:
    {value: 2.132465e-6, unit: N m s/rad,
     description: "Rotor viscous friction B_m = k I_0 / w_0, from the no-load current at 6 V",
     min: 0.0, max: 1.0e6}
  gear_ratio:
    {value: 81.0, unit: "1", description: "Gear reduction n (motor turns per output turn)",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  gear_efficiency:
    {value: 1.0, unit: "1", description: "Gear efficiency eta (output torque = eta n motor torque)",
     min: 0.0, min_exclusive: true, max: 1.0}
  load_inertia:
    {value: 0.0, unit: kg m^2, description: "Load inertia J_L on the output shaft",
     min: 0.0, max: 1.0e6}
  load_viscous_friction:
    {value: 0.0, unit: N m s/rad, description: "Load viscous friction B_L on the output shaft",
     min: 0.0, max: 1.0e6}
  load_coulomb_friction:
    {value: 0.0, unit: N m, description: "Load Coulomb friction level F_c on the output shaft",
     min: 0.0, max: 1.0e6}
  tach_constant:
    {value: 1.0, unit: V s/rad, description: "Tachogenerator constant at the output shaft",
     min: 0.0, min_exclusive: true, max: 1.0e6}

elements:
  V_a: {type: Se, role: command, input: voltage, value: 0.0, description: "Armature voltage"}
  j_elec: {type: "1", description: "Armature current (common flow)"}
  R_a: {type: R, parameter: armature_resistance}
  L_a: {type: I, parameter: armature_inductance}
  emf: {type: GY, parameter: torque_constant, description: "Ideal motor: T = k i, V_emf = k w_m"}
  j_motor: {type: "1", description: "Motor shaft speed w_m = n w"}
  J_m: {type: I, parameter: rotor_inertia}
  B_m: {type: R, parameter: rotor_viscous_friction}
  gear: {type: TF, parameter: gear_ratio, efficiency: gear_efficiency,
         description: "Gearbox: w_m = n w, T_out = eta n T_in"}
  j_load: {type: "1", description: "Output shaft speed w"}
  J_L: {type: I, parameter: load_inertia}
  B_L: {type: R, parameter: load_viscous_friction}
  F_c: {type: R, law: coulomb, parameter: load_coulomb_friction}
  T_L: {type: Se, role: load_torque, input: load_torque, value: 0.0,
        description: "Load torque opposing positive rotation"}
  tach: {type: GY, parameter: tach_constant, description: "Tachogenerator: v = k_t w"}
  tach_port: {type: Sf, role: fixed, input: tach_current, value: 0.0,
              description: "Open-circuit tach terminals: zero current, no power drawn"}

bonds:
  - {from: V_a, to: j_elec}
  - {from: j_elec, to: R_a}
  - {from: j_elec, to: L_a}
  - {from: j_elec, to: emf}
  - {from: emf, to: j_motor}
  - {from: j_motor, to: J_m}
  - {from: j_motor, to: B_m}
  - {from: j_motor, to: gear}
  - {from: gear, to: j_load}
  - {from: j_load, to: J_L}
  - {from: j_load, to: B_L}
  - {from: j_load, to: F_c}
  - {from: j_load, to: T_L}
  - {from: j_load, to: tach}
  - {from: tach, to: tach_port}

outputs:
  theta: {integral_of_flow: j_load, unit: rad, description: "Output shaft angle"}
  omega: {flow: j_load, unit: rad/s, description: "Output shaft speed"}
  current: {flow: j_elec, unit: A, description: "Armature current"}
  tach_voltage: {effort: tach_port, unit: V, description: "Tachogenerator voltage"}
  torque:
    expression: "gear_efficiency * gear_ratio * torque_constant * current"
    unit: N m
    description: "Drive torque at the output shaft"

layout:
  V_a: [0.0, 0.0]
  j_elec: [1.6, 0.0]
  R_a: [1.6, 1.3]
  L_a: [1.6, -1.3]
  emf: [3.2, 0.0]
  j_motor: [4.8, 0.0]
  J_m: [4.8, 1.3]
  B_m: [4.8, -1.3]
  gear: [6.4, 0.0]
  j_load: [8.0, 0.0]
  J_L: [8.0, 1.3]
  B_L: [9.4, 1.3]
  T_L: [9.8, 0.0]
  F_c: [9.4, -1.3]
  tach: [8.0, -1.3]
  tach_port: [8.0, -2.6]

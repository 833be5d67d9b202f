# The paper's eqs (1)-(2) exactly as printed, as a bond graph (a reading kept for comparison;
# the default is config/models/dc_motor.yaml with config/motor_sim.yaml):
#   L di/dt = V - R i - k_e omega N2/N1,   J domega/dt = k_m i N2/N1 - B omega - T_L
# with N1/N2 = 81/1, J = J_m = 13.2 g cm^2 and B = J_m/tau_m = 8.98e-5 N m s/rad. The gear
# factor N2/N1 = 1/81 multiplies both couplings, so the rotor side of the gyrator turns 81 times
# SLOWER than omega (the paper's "omega_1 N1 = omega N2"), and J and B sit on the omega side.
# The back-EMF the GY then gives is tiny (k^2/(81^2 R) = 1.4e-8 N m s/rad against B), and B
# stands in for it: the printed equations behave like the physical motor (0.738 rad/s per V,
# 14.7 ms), which is why the paper's 20-sim and LabVIEW figures look right. Parameter names follow
# dc_motor.yaml, so the sliding-mode design (controllers.motor_design) reads this model too:
# gear_ratio is N2/N1 and J, B are the output-side (load_) terms of that design's formula.
name: dc_motor_paper_literal
description: >-
  The paper's eqs (1)-(2) as printed: armature (R_a, L_a), gyrator k, a gear factor N2/N1 = 1/81
  on both couplings, and J, B = J/tau_m, T_L and a tachogenerator on the speed omega.

parameters:
  armature_resistance:
    {value: 3.13, unit: ohm, description: "Terminal resistance R_a",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  armature_inductance:
    {value: 0.333e-3, unit: H, description: "Terminal inductance L_a",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  torque_constant:
    {value: 16.8e-3, unit: N m/A, description: "Torque constant k_m = back-EMF constant k_e",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  gear_ratio:
    {value: 0.012345679012345678, unit: "1",
     description: "Gear factor on both couplings as printed, N2/N1 = 1/81 (rotor speed over omega)",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  gear_efficiency:
    {value: 1.0, unit: "1", description: "Gear efficiency (eqs (1)-(2) have none: 1)",
     min: 0.0, min_exclusive: true, max: 1.0}
  load_inertia:
    {value: 13.2e-7, unit: kg m^2, description: "J of eq (2): the rotor inertia J_m, at omega",
     min: 0.0, min_exclusive: true, max: 1.0e6}
  load_viscous_friction:
    {value: 8.98e-5, unit: N m s/rad, description: "B of eq (2): J_m / tau_m, at omega",
     min: 0.0, max: 1.0e6}
  load_coulomb_friction:
    {value: 0.0, unit: N m, description: "Coulomb friction level at omega (not in eq (2): 0)",
     min: 0.0, max: 1.0e6}
  tach_constant:
    {value: 1.0, unit: V s/rad, description: "Tachogenerator constant on omega",
     min: 0.0, min_exclusive: true, max: 1.0e6}

elements:
  V_a: {type: Se, role: command, input: voltage, value: 0.0, description: "Armature voltage V_a"}
  j_elec: {type: "1", description: "Armature current i_a (common flow)"}
  R_a: {type: R, parameter: armature_resistance}
  L_a: {type: I, parameter: armature_inductance}
  emf: {type: GY, parameter: torque_constant, description: "T_1 = k_m i_a, V_emf = k_e omega_1"}
  j_rotor: {type: "1", description: "Rotor speed omega_1 = omega N2/N1 (as printed)"}
  gear: {type: TF, parameter: gear_ratio, efficiency: gear_efficiency,
         description: "As printed: omega_1 = (N2/N1) omega, T = (N2/N1) T_1"}
  j_load: {type: "1", description: "The speed omega of eq (2)"}
  J: {type: I, parameter: load_inertia}
  B: {type: R, parameter: load_viscous_friction}
  F_c: {type: R, law: coulomb, parameter: load_coulomb_friction}
  T_L: {type: Se, role: load_torque, input: load_torque, value: 0.0,
        description: "Load torque T_L of eq (2)"}
  tach: {type: GY, parameter: tach_constant, description: "Tachogenerator: v = k_t omega"}
  tach_port: {type: Sf, role: fixed, input: tach_current, value: 0.0,
              description: "Open-circuit tach terminals: zero current, no power drawn"}

bonds:
  - {from: V_a, to: j_elec}
  - {from: j_elec, to: R_a}
  - {from: j_elec, to: L_a}
  - {from: j_elec, to: emf}
  - {from: emf, to: j_rotor}
  - {from: j_rotor, to: gear}
  - {from: gear, to: j_load}
  - {from: j_load, to: J}
  - {from: j_load, to: B}
  - {from: j_load, to: F_c}
  - {from: j_load, to: T_L}
  - {from: j_load, to: tach}
  - {from: tach, to: tach_port}

outputs:
  theta: {integral_of_flow: j_load, unit: rad, description: "Angle, the integral of omega"}
  omega: {flow: j_load, unit: rad/s, description: "The speed omega of eq (2)"}
  current: {flow: j_elec, unit: A, description: "Armature current"}
  tach_voltage: {effort: tach_port, unit: V, description: "Tachogenerator voltage"}
  torque:
    expression: "gear_efficiency * gear_ratio * torque_constant * current"
    unit: N m
    description: "Torque on the omega side, k_m i_a N2/N1"

layout:
  V_a: [0.0, 0.0]
  j_elec: [1.6, 0.0]
  R_a: [1.6, 1.3]
  L_a: [1.6, -1.3]
  emf: [3.2, 0.0]
  j_rotor: [4.8, 0.0]
  gear: [6.4, 0.0]
  j_load: [8.0, 0.0]
  J: [8.0, 1.3]
  B: [9.4, 1.3]
  T_L: [9.8, 0.0]
  F_c: [9.4, -1.3]
  tach: [8.0, -1.3]
  tach_port: [8.0, -2.6]

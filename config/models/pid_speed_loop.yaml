# Paper Fig 9: the whole speed loop as one bond graph: the op-amp PID of Fig 8
# (pid_opamp.yaml), the geared DC motor of dc_motor.yaml, the tachogenerator GY whose voltage is
# sensed by an activated bond (De: no current, no torque on the shaft) and fed to the error
# junction, and the power amplifier as a modulated effort source driven by the PID output.
# Physical parts: the motor, gear, load, tachogenerator and the op-amp circuit. Computational
# (signal) parts: the activated bonds v_t and u_cmd. Linear: the exact matrix-exponential
# integrator applies. Input v_ref (the speed reference as a tach voltage, k_t omega_ref) and the
# load torque. Format: docs/bond_graph.md. All values SI.
name: pid_speed_loop
description: >-
  PID speed loop of Fig 9: op-amp PID (Fig 8) -> power amplifier (MSe) -> geared DC motor ->
  tachogenerator (GY) -> activated bond -> error junction e = v_ref - v_t.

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
  k_p: {value: 1.0, unit: "1", description: "Proportional gain k_p = R_2/R_1", min: 0.0, max: 1.0e6}
  k_i: {value: 100.0, unit: 1/s, description: "Integral gain k_i = 1/(R_i C_i)",
        min: 0.0, min_exclusive: true, max: 1.0e6}
  k_d: {value: 0.01, unit: s, description: "Derivative gain k_d = R_f C_d",
        min: 0.0, min_exclusive: true, max: 1.0e3}
  derivative_time_constant:
    {value: 1.0e-3, unit: s, description: "Derivative filter T = R_s C_d (paper: 1 ms)",
     min: 0.0, min_exclusive: true, max: 10.0}
  r_0: {value: 1.0e4, unit: ohm, description: "Base resistance: R_1 = R_sp = R_si = R_sd = R_sum",
        min: 0.0, min_exclusive: true, max: 1.0e9}
  c_0: {value: 1.0e-6, unit: F, description: "Base capacitance: C_i = C_d",
        min: 0.0, min_exclusive: true, max: 1.0}
  open_loop_gain:
    {value: 1.0e5, unit: "1", description: "Op-amp open-loop gain G (used when ideal: false)",
     min: 1.0, max: 1.0e15}

elements:
  v_ref: {type: Se, role: reference, input: v_ref,
          description: "Speed reference as a tachogenerator voltage, k_t omega_ref"}
  j_err: {type: "1", description: "Error e = v_ref - v_t (a difference of efforts)"}
  tach_fb: {type: MSe, expression: "v_t", description: "Tach voltage, from the activated bond v_t"}
  n_e: {type: "0", description: "Error node"}
  # P: inverting amplifier
  j_r1: {type: "1"}
  R_1: {type: R, parameter: r_0}
  n_p: {type: "0", description: "Virtual earth of the P stage"}
  j_r2: {type: "1"}
  R_2: {type: R, parameter: k_p * r_0}
  v_p: {type: "0", description: "P stage output -k_p e"}
  oa_p: {type: OpAmp, minus: n_p, gain: open_loop_gain, ideal: true}
  # I: integrator
  j_ri: {type: "1"}
  R_i: {type: R, parameter: 1 / (k_i * c_0)}
  n_i: {type: "0", description: "Virtual earth of the integrator"}
  j_ci: {type: "1"}
  C_i: {type: C, parameter: c_0}
  v_i: {type: "0", description: "Integrator output -k_i int(e)"}
  oa_i: {type: OpAmp, minus: n_i, gain: open_loop_gain, ideal: true}
  # D: differentiator with the series filter resistor R_s
  j_d: {type: "1"}
  R_s: {type: R, parameter: derivative_time_constant / c_0}
  C_d: {type: C, parameter: c_0}
  n_d: {type: "0", description: "Virtual earth of the differentiator"}
  j_rf: {type: "1"}
  R_f: {type: R, parameter: k_d / c_0}
  v_d: {type: "0", description: "Differentiator output -k_d s e/(T s + 1)"}
  oa_d: {type: OpAmp, minus: n_d, gain: open_loop_gain, ideal: true}
  # summing inverter
  j_a: {type: "1"}
  R_sp: {type: R, parameter: r_0}
  j_b: {type: "1"}
  R_si: {type: R, parameter: r_0}
  j_c: {type: "1"}
  R_sd: {type: R, parameter: r_0}
  n_s: {type: "0", description: "Virtual earth of the summer"}
  j_s: {type: "1"}
  R_sum: {type: R, parameter: r_0}
  v_u: {type: "0", description: "Controller output u"}
  oa_s: {type: OpAmp, minus: n_s, gain: open_loop_gain, ideal: true}
  drive: {type: MSe, expression: "u_cmd", description: "Power amplifier: armature voltage = controller output u"}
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
  n_tach: {type: "0", description: "Tachogenerator terminals"}
  v_t: {type: De, description: "Activated bond: tach voltage sensed, no current drawn"}


bonds:
  - {from: v_ref, to: j_err}
  - {from: j_err, to: tach_fb}
  - {from: j_err, to: n_e}
  - {from: n_e, to: j_r1}
  - {from: j_r1, to: R_1}
  - {from: j_r1, to: n_p}
  - {from: n_p, to: j_r2}
  - {from: j_r2, to: R_2}
  - {from: j_r2, to: v_p}
  - {from: oa_p, to: v_p}
  - {from: n_e, to: j_ri}
  - {from: j_ri, to: R_i}
  - {from: j_ri, to: n_i}
  - {from: n_i, to: j_ci}
  - {from: j_ci, to: C_i}
  - {from: j_ci, to: v_i}
  - {from: oa_i, to: v_i}
  - {from: n_e, to: j_d}
  - {from: j_d, to: R_s}
  - {from: j_d, to: C_d}
  - {from: j_d, to: n_d}
  - {from: n_d, to: j_rf}
  - {from: j_rf, to: R_f}
  - {from: j_rf, to: v_d}
  - {from: oa_d, to: v_d}
  - {from: v_p, to: j_a}
  - {from: j_a, to: R_sp}
  - {from: j_a, to: n_s}
  - {from: v_i, to: j_b}
  - {from: j_b, to: R_si}
  - {from: j_b, to: n_s}
  - {from: v_d, to: j_c}
  - {from: j_c, to: R_sd}
  - {from: j_c, to: n_s}
  - {from: n_s, to: j_s}
  - {from: j_s, to: R_sum}
  - {from: j_s, to: v_u}
  - {from: oa_s, to: v_u}
  - {from: drive, to: j_elec}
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
  - {from: tach, to: n_tach}
  - {from: n_tach, to: v_t}

signals:
  u_cmd: {effort: v_u, unit: V, description: "PID output to the power amplifier (activated bond)"}

outputs:
  omega: {flow: j_load, unit: rad/s, description: "Output shaft speed"}
  u: {effort: v_u, unit: V, description: "Controller output = armature voltage"}
  e: {effort: n_e, unit: V, description: "Error voltage v_ref - v_t"}
  theta: {integral_of_flow: j_load, unit: rad, description: "Output shaft angle"}
  current: {flow: j_elec, unit: A, description: "Armature current"}
  tach_voltage: {effort: n_tach, unit: V, description: "Tachogenerator voltage"}

layout:
  j_err: [0.0, 0.0]
  n_e: [1.6, 0.0]
  j_r1: [3.0, 2.6]
  R_1: [3.0, 3.7]
  n_p: [4.6, 2.6]
  j_r2: [6.2, 2.6]
  R_2: [6.2, 3.7]
  v_p: [7.8, 2.6]
  oa_p: [7.8, 3.7]
  j_ri: [3.0, 0.0]
  R_i: [3.0, 1.1]
  n_i: [4.6, 0.0]
  j_ci: [6.2, 0.0]
  C_i: [6.2, 1.1]
  v_i: [7.8, 0.0]
  oa_i: [7.8, 1.1]
  j_d: [3.0, -2.6]
  R_s: [2.4, -3.7]
  C_d: [3.6, -3.7]
  n_d: [4.6, -2.6]
  j_rf: [6.2, -2.6]
  R_f: [6.2, -3.7]
  v_d: [7.8, -2.6]
  oa_d: [7.8, -3.7]
  j_a: [9.4, 2.6]
  R_sp: [9.4, 3.7]
  j_b: [9.4, 0.0]
  R_si: [9.4, 1.1]
  j_c: [9.4, -2.6]
  R_sd: [9.4, -3.7]
  n_s: [11.0, 0.0]
  j_s: [12.4, 0.0]
  R_sum: [12.4, 1.1]
  v_u: [14.0, 0.0]
  oa_s: [14.0, 1.1]
  v_ref: [-1.6, 0.0]
  tach_fb: [0.0, -1.3]
  drive: [12.0, -7.0]
  j_elec: [13.6, -7.0]
  R_a: [13.6, -5.7]
  L_a: [13.6, -8.3]
  emf: [15.2, -7.0]
  j_motor: [16.8, -7.0]
  J_m: [16.8, -5.7]
  B_m: [16.8, -8.3]
  gear: [18.4, -7.0]
  j_load: [20.0, -7.0]
  J_L: [20.0, -5.7]
  B_L: [21.4, -5.7]
  T_L: [21.8, -7.0]
  F_c: [21.4, -8.3]
  tach: [20.0, -8.3]
  n_tach: [20.0, -9.6]
  v_t: [20.0, -10.9]

# Paper Fig 16 on the real motor: the ARSMC bond graph of arsmc_controller.yaml closed around
# the geared DC motor of dc_motor.yaml in one graph. Physical: the motor, gear and load (and the
# power amplifier's output, an MSe with its 12 V limit). Computational: the controller sub-graphs
# (sliding variable, reaching resistors, adaptive MTF, adaptation integrator), coupled to the
# motor only by activated bonds (theta_m, omega_m in; the drive's command out). Nonlinear
# (J_hat w, s w, sat, projection, clamp): derive_general + RK4, or a tight ODE solver.
# Inputs: theta_d, omega_d, accel_d (signal inputs) and the load torque. Format: docs/bond_graph.md.
name: arsmc_loop
description: >-
  ARSMC (Fig 16) driving the geared DC motor (Table 1) through a 12 V power amplifier, as one
  bond graph (voltage-referred law, boundary layer sat(s/phi)).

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
  c: {value: 5.0, unit: 1/s, description: "Sliding-surface slope c", min: 0.0, min_exclusive: true, max: 1.0e9}
  k_s: {value: 50.0, unit: V s/rad, description: "Proportional reaching gain k_s", min: 0.0, max: 1.0e9}
  k: {value: 15.01, unit: V, description: "Switching gain k", min: 0.0, max: 1.0e9}
  phi: {value: 0.5, unit: rad/s, description: "Boundary-layer width phi of sat(s/phi)",
        min: 0.0, min_exclusive: true, max: 1.0e9}
  gamma: {value: 50.0, unit: "rad^2/(V s^3)", description: "Adaptation gain gamma",
          min: 0.0, min_exclusive: true, max: 1.0e12}
  inertia_min: {value: 0.009960107142857142, unit: V s^2/rad,
                description: "J_min = 0.5 x the voltage-referred inertia R J_eq/(eta n k)",
                min: 0.0, min_exclusive: true, max: 1.0e9}
  inertia_max: {value: 0.029880321428571426, unit: V s^2/rad,
                description: "J_max = 1.5 x the voltage-referred inertia", min: 0.0, min_exclusive: true, max: 1.0e9}
  inertia_estimate_initial: {value: 0.019920214285714284, unit: V s^2/rad,
                             description: "J_hat(0), the middle of [J_min, J_max]",
                             min: 0.0, min_exclusive: true, max: 1.0e9}
  u_max: {value: 12.0, unit: V, description: "Power amplifier limit", min: 0.0, min_exclusive: true, max: 1.0e6}

inputs:
  theta_d: {unit: rad, description: "Desired angle"}
  omega_d: {unit: rad/s, description: "Desired speed"}
  accel_d: {unit: rad/s^2, description: "Desired acceleration"}

elements:
  # Sliding variable s = c e + e' (e = theta - theta_d) imposed as a flow on 1_s; the reaching
  # terms are resistors on it: R:k_s (linear) and R:k (the switching law, here the boundary
  # layer k sat(s/phi)); the MSf's effort is what they take, u_r = k_s s + k sat(s/phi).
  s_src: {type: MSf, expression: "c * (theta_m - theta_d) + (omega_m - omega_d)",
          description: "Sliding variable s (computational)"}
  j_s: {type: "1", description: "Common flow s"}
  R_ks: {type: R, parameter: k_s, description: "Proportional reaching term k_s s"}
  R_sw: {type: R, law: expression, expression: "k * sat(flow / phi)",
         description: "Switching term k sat(s/phi): a nonlinear R"}
  # Adaptive term u_a = J_hat w, w = theta_d'' - c e': an MTF modulated by J_hat ("a gain").
  w_src: {type: MSe, expression: "accel_d - c * (omega_m - omega_d)", description: "w"}
  gain: {type: MTF, parameter: J_hat, orientation: "f1 = m f2",
         description: "e2 = J_hat e1: u_a = J_hat w (modulus = the estimate, a signal)"}
  n_ua: {type: "0"}
  ua_sense: {type: De, description: "Activated bond: u_a sensed, no power drawn"}
  # Adaptation law (eqs 18, 19): an I of inertance 1/gamma integrates the projected -s w, so its
  # flow is J_hat (J_hat' = gamma e).
  adapt: {type: MSe,
          expression: "Piecewise((0, (J_hat >= inertia_max) & (-s_v * w_v > 0)), (0, (J_hat <= inertia_min) & (-s_v * w_v < 0)), (-s_v * w_v, True))",
          description: "Projected adaptation effort proj(-s w) (eq 19)"}
  j_J: {type: "1", description: "Common flow J_hat"}
  I_J: {type: I, parameter: 1 / gamma, description: "Adaptation integrator: p' = proj(-s w), J_hat = gamma p"}
  drive: {type: MSe, expression: "Max(-u_max, Min(u_max, ua_sense - u_r))",
          description: "Power amplifier with its 12 V limit: armature voltage = clamp(u)"}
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


bonds:
  - {from: s_src, to: j_s}
  - {from: j_s, to: R_ks}
  - {from: j_s, to: R_sw}
  - {from: w_src, to: gain}
  - {from: gain, to: n_ua}
  - {from: n_ua, to: ua_sense}
  - {from: adapt, to: j_J}
  - {from: j_J, to: I_J}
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


signals:
  s_v: {flow: j_s, unit: rad/s, description: "Sliding variable s"}
  u_r: {effort: s_src, unit: V, description: "Robust terms k_s s + k sat(s/phi) (the MSf's effort)"}
  w_v: {effort: w_src, unit: rad/s^2, description: "w = theta_d'' - c e'"}
  J_hat: {flow: j_J, unit: V s^2/rad, description: "Inertia estimate (the I's flow)"}
  theta_m: {integral_of_flow: j_load, unit: rad, description: "Measured angle (activated bond)"}
  omega_m: {flow: j_load, unit: rad/s, description: "Measured speed (activated bond)"}

initial:
  I_J: {flow: inertia_estimate_initial}

outputs:
  theta: {expression: "theta_m", unit: rad, description: "Output shaft angle"}
  omega: {expression: "omega_m", unit: rad/s, description: "Output shaft speed"}
  current: {flow: j_elec, unit: A, description: "Armature current"}
  u_unsat: {expression: "ua_sense - u_r", unit: V,
            description: "Command before the clamp: J_hat w - k_s s - k sat(s/phi) (eq 15)"}
  error: {expression: "theta_m - theta_d", unit: rad}
  error_rate: {expression: "omega_m - omega_d", unit: rad/s}
  sliding_surface: {expression: "s_v", unit: rad/s}
  inertia_estimate: {expression: "J_hat", unit: V s^2/rad}
  u_a: {expression: "ua_sense", unit: V, description: "Adaptive term J_hat w"}
  u_s1: {expression: "-k_s * s_v", unit: V}
  u_s2: {expression: "-k * sat(s_v / phi)", unit: V}
  voltage: {expression: "Max(-u_max, Min(u_max, u_unsat))", unit: V, description: "Armature voltage"}

layout:
  s_src: [0.0, 0.0]
  j_s: [1.6, 0.0]
  R_ks: [1.6, 1.2]
  R_sw: [1.6, -1.2]
  w_src: [4.0, 0.0]
  gain: [5.6, 0.0]
  n_ua: [7.0, 0.0]
  ua_sense: [7.0, -1.2]
  adapt: [9.4, 0.0]
  j_J: [11.0, 0.0]
  I_J: [11.0, 1.2]
  drive: [0.0, -4.0]
  j_elec: [1.6, -4.0]
  R_a: [1.6, -2.7]
  L_a: [1.6, -5.3]
  emf: [3.2, -4.0]
  j_motor: [4.8, -4.0]
  J_m: [4.8, -2.7]
  B_m: [4.8, -5.3]
  gear: [6.4, -4.0]
  j_load: [8.0, -4.0]
  J_L: [8.0, -2.7]
  B_L: [9.4, -2.7]
  T_L: [9.8, -4.0]
  F_c: [9.4, -5.3]

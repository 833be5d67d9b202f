# Paper Fig 16: the adaptive robust sliding-mode controller (eqs 15, 18, 19) as a bond graph,
# alone (the plant is outside; the bond_graph_controller node runs it). All of it is
# computational (a pseudo bond graph: power in it is fictitious): an MSf imposes the sliding
# variable s on a 1-junction holding R:k_s and the switching law as a nonlinear R (boundary
# layer k sat(s/phi)); "MTF ... can be considered as a gain": u_a = J_hat w through an MTF whose
# modulus is the estimate; the adaptation "integrator" is an I of inertance 1/gamma driven by the
# projected effort proj(-s w) of eq 19, so its flow is J_hat. Voltage-referred units (the law's J
# is R J_eq/(eta n k) = 0.0199 V s^2/rad for Table 1). The whole loop with the motor:
# arsmc_loop.yaml. Format: docs/bond_graph.md.
name: arsmc_controller
description: >-
  ARSMC of Fig 16 as a bond graph: sliding variable (MSf), R:k_s and R:k sat(s/phi), adaptive
  term through an MTF modulated by J_hat, adaptation integrator I:1/gamma with projection.

parameters:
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

inputs:
  theta: {unit: rad, description: "Measured angle"}
  omega: {unit: rad/s, description: "Measured speed"}
  theta_d: {unit: rad, description: "Desired angle"}
  omega_d: {unit: rad/s, description: "Desired speed"}
  accel_d: {unit: rad/s^2, description: "Desired acceleration"}

elements:
  # Sliding variable s = c e + e' (e = theta - theta_d) imposed as a flow on 1_s; the reaching
  # terms are resistors on it: R:k_s (linear) and R:k (the switching law, here the boundary
  # layer k sat(s/phi)); the MSf's effort is what they take, u_r = k_s s + k sat(s/phi).
  s_src: {type: MSf, expression: "c * (theta - theta_d) + (omega - omega_d)",
          description: "Sliding variable s (computational)"}
  j_s: {type: "1", description: "Common flow s"}
  R_ks: {type: R, parameter: k_s, description: "Proportional reaching term k_s s"}
  R_sw: {type: R, law: expression, expression: "k * sat(flow / phi)",
         description: "Switching term k sat(s/phi): a nonlinear R"}
  # Adaptive term u_a = J_hat w, w = theta_d'' - c e': an MTF modulated by J_hat ("a gain").
  w_src: {type: MSe, expression: "accel_d - c * (omega - omega_d)", description: "w"}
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

bonds:
  - {from: s_src, to: j_s}
  - {from: j_s, to: R_ks}
  - {from: j_s, to: R_sw}
  - {from: w_src, to: gain}
  - {from: gain, to: n_ua}
  - {from: n_ua, to: ua_sense}
  - {from: adapt, to: j_J}
  - {from: j_J, to: I_J}

signals:
  s_v: {flow: j_s, unit: rad/s, description: "Sliding variable s"}
  u_r: {effort: s_src, unit: V, description: "Robust terms k_s s + k sat(s/phi) (the MSf's effort)"}
  w_v: {effort: w_src, unit: rad/s^2, description: "w = theta_d'' - c e'"}
  J_hat: {flow: j_J, unit: V s^2/rad, description: "Inertia estimate (the I's flow)"}

initial:
  I_J: {flow: inertia_estimate_initial}

outputs:
  u_unsat: {expression: "ua_sense - u_r", unit: V,
            description: "Command before the clamp: J_hat w - k_s s - k sat(s/phi) (eq 15)"}
  error: {expression: "theta - theta_d", unit: rad}
  error_rate: {expression: "omega - omega_d", unit: rad/s}
  sliding_surface: {expression: "s_v", unit: rad/s}
  inertia_estimate: {expression: "J_hat", unit: V s^2/rad}
  u_a: {expression: "ua_sense", unit: V, description: "Adaptive term J_hat w"}
  u_s1: {expression: "-k_s * s_v", unit: V}
  u_s2: {expression: "-k * sat(s_v / phi)", unit: V}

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

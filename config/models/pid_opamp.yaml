# Paper Fig 8: the PID controller as a bond graph of operational amplifiers (a reconstruction
# from the text: "inverter, differential and integral operational amplifiers"). Every part is a
# physical circuit (resistors, capacitors, op-amps); the op-amps' sensing of their inverting node
# is an activated bond (no current drawn), their outputs are modulated effort sources.
# Format: docs/bond_graph.md. All values SI.
#
# Component values follow from the gains by these formulas (base resistance r_0, base
# capacitance c_0; every stage inverts, the summing inverter inverts back):
#   P stage:  R_1 = r_0,              R_2 = k_p r_0           ->  -k_p e
#   I stage:  C_i = c_0,              R_i = 1 / (k_i c_0)     ->  -k_i e / s
#   D stage:  C_d = c_0,  R_f = k_d / c_0,  R_s = T / c_0     ->  -k_d s e / (T s + 1)
#   summer:   R_sp = R_si = R_sd = R_sum = r_0                   ->  u = -(v_P + v_I + v_D)
# so u = k_p e + k_i e / s + k_d s e / (T s + 1): the PID with the 1 ms derivative filter.
# R_s is what keeps C_d in integral causality: without it, the ideal differentiator's C_d is in
# derivative causality (its charge is fixed by the input), see docs/bond_graph.md.
name: pid_opamp
description: >-
  Op-amp PID (Fig 8): inverting amplifier (P), integrator (I), differentiator with a series
  filter resistor (D) and a summing inverter; input the error voltage e, output the command u.

parameters:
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
  e_src: {type: Se, role: reference, input: error, description: "Error voltage e (Se:u of Fig 8)"}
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

bonds:
  - {from: e_src, to: n_e}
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

outputs:
  u: {effort: v_u, unit: V, description: "Controller output (command)"}
  e: {effort: n_e, unit: V, description: "Error voltage"}
  d_branch_current: {flow: j_d, unit: A, description: "Current through R_s and C_d"}
  e_dot: {expression: "d_branch_current / c_0", unit: V/s,
          description: "Filtered error rate s e/(T s + 1), Fig 11's phase-plane axis"}
  p_term: {expression: "-v_p_out", unit: V, description: "P term k_p e"}
  i_term: {expression: "-v_i_out", unit: V, description: "I term k_i int(e)"}
  d_term: {expression: "-v_d_out", unit: V, description: "D term k_d s e/(T s + 1)"}
  v_p_out: {effort: v_p, unit: V, description: "P stage output voltage"}
  v_i_out: {effort: v_i, unit: V, description: "Integrator output voltage"}
  v_d_out: {effort: v_d, unit: V, description: "Differentiator output voltage"}

layout:
  e_src: [0.0, 0.0]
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

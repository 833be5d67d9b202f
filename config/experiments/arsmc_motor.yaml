# Paper Figs 17/18: the ARSMC on the real DC motor of Table 1 (section 4.4), as the paper
# describes it ("the speed has no oscillation"; "less oscillation and small amplification
# control signal input" than Fig 15). The law's J is the voltage-referred inertia
# R J_eq/(eta n k) = 0.0199 V s^2/rad, computed from the motor parameters; J_hat is bounded to
# [0.5, 1.5] times it. Readings (docs/controllers.md, "Figs 17/18"):
# * rate: the paper's LabVIEW loop is a continuous simulation whose step must be shorter than
#   L/R = 0.106 ms (section 2.1); 10 kHz is that, and it keeps the sampled s-loop of the
#   linear reaching gain g = k_s + k/phi = 80 V s/rad at pole 0.59 (stable for T < 0.50 ms,
#   non-oscillating for T < 0.24 ms). At 1 kHz the same gains chatter: arsmc_motor_1khz.yaml.
# * "with saturation": the saturation function sat(s/phi) replacing sign(s) (the standard
#   chattering remedy of the book the paper follows), phi = 0.5 rad/s: 5x the smallest phi
#   with a non-oscillating sampled pole at 10 kHz (0.10 rad/s) and 6.6x the one-step change of
#   s that sign(s) would cause (k T/J_v = 0.075 rad/s). The 12 V drive limit stays on as a
#   physical limit (and as the law's clamp); it is never reached.
name: arsmc_motor
description: ARSMC of the geared DC motor (Table 1) tracking sin t at 10 kHz with sat(s/phi), 12 V limit (Figs 17-18).
parameters: ../motor_sim.yaml
duration: 10.0
plant:
  period: 0.0001               # s, 10 kHz: near continuous for these gains
  saturation_enabled: true
  voltage_max: 12.0            # V
  initial_position: 0.2        # rad
reference:
  quantity: theta
  profile: {type: sine, amplitude: 1.0, angular_frequency: 1.0}
controllers:
  - type: arsmc
    design: {voltage_referred: true, inertia_bounds: [0.5, 1.5]}
    gains: {c: 5.0, k_s: 50.0, gamma: 50.0, k: 15.01, boundary_layer: sat, boundary_width: 0.5, u_min: -12.0, u_max: 12.0}

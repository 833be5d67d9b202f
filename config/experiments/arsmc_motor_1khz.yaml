# Teaching case for Figs 17/18: the paper's section 4.4 ARSMC on the real DC motor as a digital
# drive would run it, at 1 kHz with sign(s) and the 12 V limit. It chatters: the sampled s-loop
# is unstable at this rate (k_s T/J_v = 50 * 0.001/0.0199 = 2.5 > 2; the bound is
# T < (2 J_v/b_v) artanh(b_v/k_s) = 0.80 ms, docs/controllers.md), and the switching gain
# k = 15.01 V alone exceeds the 12 V limit, so u is bang-bang at +-12 V for the whole run
# (`servo-sim metrics DIR --json`: time_at_limit ~ 10 s). The default arsmc_motor.yaml is the
# near-continuous reproduction (10 kHz, sat(s/phi)).
name: arsmc_motor_1khz
description: ARSMC of the geared DC motor at 1 kHz with sign(s) and 12 V saturation (digital Figs 17-18, chattering).
parameters: ../motor_sim.yaml
duration: 10.0
plant:
  period: 0.001                # s, 1 kHz: past the sampled-data bound of k_s = 50
  saturation_enabled: true
  voltage_max: 12.0            # V
  initial_position: 0.2        # rad
reference:
  quantity: theta
  profile: {type: sine, amplitude: 1.0, angular_frequency: 1.0}
controllers:
  - type: arsmc
    design: {voltage_referred: true, inertia_bounds: [0.5, 1.5]}
    gains: {c: 5.0, k_s: 50.0, gamma: 50.0, k: 15.01, boundary_layer: sign, u_min: -12.0, u_max: 12.0}

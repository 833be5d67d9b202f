# Paper Figs 17/18: the ARSMC on the real DC motor of Table 1 (section 4.4), voltage saturation
# on. The law's J is the voltage-referred inertia R J_eq/(eta n k) (about 0.02 V s^2/rad),
# computed from the motor parameters; J_hat is bounded to [0.5, 1.5] times it.
name: arsmc_motor
description: ARSMC of the geared DC motor (Table 1) tracking sin t with 12 V saturation (Figs 17-18).
parameters: ../motor_sim.yaml
duration: 10.0
plant:
  period: 0.001
  saturation_enabled: true
  voltage_max: 12.0            # V
  initial_position: 0.2        # rad
reference:
  quantity: theta
  profile: {type: sine, amplitude: 1.0, angular_frequency: 1.0}
controllers:
  - type: arsmc
    design: {voltage_referred: true, inertia_bounds: [0.5, 1.5]}
    gains: {c: 5.0, k_s: 50.0, gamma: 50.0, k: 15.01, u_min: -12.0, u_max: 12.0}

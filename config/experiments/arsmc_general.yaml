# Paper Figs 14/15: adaptive robust SMC (eq 15, projection law 19) on the general model, J = 1.
name: arsmc_general
description: ARSMC of the general inertia model (J = 1) tracking sin t, J_hat in [0.5, 1.5] (Figs 14-15).
model: ../models/inertia.yaml
duration: 20.0
plant:
  period: 0.001
  substeps: 10
  saturation_enabled: false
  output_torque_rating: 0.0    # no rated gear (Table 2 rates the motor's gearhead)
  initial_position: 0.25
  initial_velocity: 0.0
  model:
    inertia: 1.0
    viscous_friction: 0.5
    coulomb_friction: 1.5
reference:
  quantity: theta
  profile: {type: sine, amplitude: 1.0, angular_frequency: 1.0}
controllers:
  - type: arsmc
    gains: {c: 15.0, k_s: 15.0, gamma: 200.0, k: 6.01, inertia_min: 0.5, inertia_max: 1.5}

# Paper Fig 13: the simple SMC (eq 9) on the general model J theta'' = u - F, J = 10,
# F = 0.5 theta' + 1.5 sign(theta') opposing motion, tracking theta_d = sin t.
name: smc_general
description: Simple sliding-mode control of the general inertia model tracking sin t (Fig 13).
model: ../models/inertia.yaml
duration: 20.0                 # s
plant:
  period: 0.001                # s, 1 kHz control
  substeps: 10
  saturation_enabled: false    # the general model has no voltage limit
  output_torque_rating: 0.0    # nor a rated gear (Table 2 rates the motor's gearhead)
  initial_position: 0.3        # rad
  initial_velocity: 1.0        # rad/s
  model:
    inertia: 10.0
    viscous_friction: 0.5
    coulomb_friction: 1.5
reference:
  quantity: theta
  profile: {type: sine, amplitude: 1.0, angular_frequency: 1.0}   # theta_d = sin t
controllers:
  - type: smc
    gains: {c: 0.5, k: 0.5, inertia: 10.0}

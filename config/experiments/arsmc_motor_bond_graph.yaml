# Paper Figs 17/18 with the bond-graph ARSMC of Fig 16 (config/models/arsmc_controller.yaml) as
# the controller node: the same plant (10 kHz), reference and gains as arsmc_motor.yaml, with its
# boundary layer sat(s/phi), phi = 0.5 rad/s (the model's default). The bond graph is sampled with the update order of
# controllers/arsmc.py ("euler": the command from the current estimate, then one explicit Euler
# step of the adaptation integrator I_J, clipped to [J_min, J_max] / gamma in its momentum).
name: arsmc_motor_bond_graph
description: Bond-graph ARSMC (Fig 16) of the geared DC motor tracking sin t with 12 V saturation (Figs 17-18).
parameters: ../motor_sim.yaml
duration: 10.0
plant:
  period: 0.0001               # s, 10 kHz as arsmc_motor.yaml
  saturation_enabled: true
  voltage_max: 12.0            # V
  initial_position: 0.2        # rad
reference:
  quantity: theta
  profile: {type: sine, amplitude: 1.0, angular_frequency: 1.0}
controllers:
  - type: bond_graph
    gains:
      model_file: ../models/arsmc_controller.yaml
      inputs: "theta = theta; omega = omega; theta_d = theta_d; omega_d = omega_d; accel_d = accel_d"
      command: u_unsat
      discretization: euler
      state_limits: "p_I_J = inertia_min / gamma, inertia_max / gamma"
      feedback: state
      u_min: -12.0
      u_max: 12.0

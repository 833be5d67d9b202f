# Paper Fig 10 with the op-amp PID of Fig 8 as the controller node, as a 1 kHz digital drive (the
# paper's near-continuous setting is pid_speed_bond_graph_paper.yaml): the bond graph
# config/models/pid_opamp.yaml run by bond_graph_controller, sampled at the plant period with the
# zero-order-hold rule (the exact c2d of the op-amp circuit). Same loop as pid_speed_ki_sweep.yaml
# (k_p = 1, k_d = 0.01, T = 1 ms, k_i swept), whose block PID differs only in its sampling rule
# (backward-rectangle integral, no derivative kick on the first sample): REPORT.md tabulates it.
name: pid_speed_bond_graph
description: Op-amp PID bond graph (Fig 8) as the speed controller of the DC motor, k_i swept (Fig 10).
parameters: ../motor_sim.yaml
duration: 0.3                  # s
plant:
  period: 0.001                # s
reference:
  quantity: omega
  profile: {type: step, final: 1.0, start_time: 0.0}   # rad/s
controllers:
  - type: bond_graph
    gains:
      model_file: ../models/pid_opamp.yaml
      inputs: "error = tach_constant * omega_d - tach_voltage"
      command: u
      parameters: "k_i=100"
      feedback: tach_voltage
sweep:
  controllers.0.gains.parameters: ["k_i=100", "k_i=200", "k_i=400", "k_i=800"]

# Paper Fig 10 with the op-amp PID of Fig 8 as the controller node at the paper's setting: sampled
# at 50 kHz (T = T_f/50) from rest, as pid_speed_ki_sweep_paper.yaml, so that "the results of the
# two methods are the same" is checked on the figure shipped (REPORT.md). The node is: the bond graph
# config/models/pid_opamp.yaml run by bond_graph_controller, sampled at the plant period with the
# zero-order-hold rule (the exact c2d of the op-amp circuit). Same loop as
# pid_speed_ki_sweep_paper.yaml (k_p = 1, k_d = 0.01, T_f = 1 ms, k_i swept); at 50 kHz the two
# sampling rules agree within 0.003 rad/s, at 1 kHz they differ by 0.44 (REPORT.md breaks it down).
name: pid_speed_bond_graph_paper
description: Op-amp PID bond graph (Fig 8) as the speed controller of the DC motor, k_i swept, near-continuous (Fig 10).
parameters: ../motor_sim.yaml
duration: 0.3                  # s
plant:
  period: 0.00002              # s: 50 kHz, near the continuous loop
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

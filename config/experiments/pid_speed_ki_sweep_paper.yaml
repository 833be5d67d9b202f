# Paper Figs 10/11: PID speed loop on the tachogenerator voltage of the DC motor, k_p = 1,
# k_d = 0.01 (derivative low-pass 1 ms), k_i swept: one run (and one bag) per value.
# The tachogenerator is unity (1 V s/rad), so the 1 rad/s speed step is a 1 V reference.
# At the paper's setting: its 20-sim and LabVIEW runs are continuous simulations started from
# rest, so the loop is sampled at 50 kHz (T = T_f/50: each overshoot within 0.2 points of the
# continuous closed loop, REPORT.md) with the derivative filter and the integrator at rest (the
# step's derivative kick k_d/T_f, as a continuous PID switched on from rest gives it). The 1 kHz
# digital drive, what the lab and most tests run, is pid_speed_ki_sweep.yaml.
name: pid_speed_ki_sweep_paper
description: PID speed step on the geared DC motor with tachogenerator feedback, k_i swept, near-continuous (Figs 10-11).
parameters: ../motor_sim.yaml
duration: 0.3                  # s
plant:
  period: 0.00002              # s: 50 kHz, near the continuous loop
reference:
  quantity: omega
  profile: {type: step, final: 1.0, start_time: 0.0}   # rad/s
controllers:
  - type: pid
    gains: {kp: 1.0, ki: 100.0, kd: 0.01, derivative_time_constant: 0.001, derivative_filter_start: rest,
            feedback: tach_voltage}
sweep:
  controllers.0.gains.ki: [100.0, 200.0, 400.0, 800.0]

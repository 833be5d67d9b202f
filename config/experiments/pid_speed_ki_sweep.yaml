# Figs 10/11 as a 1 kHz digital drive (a labelled variant; the paper's setting is
# pid_speed_ki_sweep_paper.yaml): PID speed loop on the tachogenerator voltage of the DC motor,
# k_p = 1, k_d = 0.01 (derivative low-pass 1 ms), k_i swept, sampled at T = T_f = 1 ms with the
# derivative filter charged to e(0) (no kick). Overshoots are 8-13 points above the continuous
# loop's: REPORT.md breaks the difference down.
# The tachogenerator is unity (1 V s/rad), so the 1 rad/s speed step is a 1 V reference.
name: pid_speed_ki_sweep
description: PID speed step on the geared DC motor with tachogenerator feedback, k_i swept, sampled at 1 kHz (Figs 10-11 variant).
parameters: ../motor_sim.yaml
duration: 0.3                  # s
plant:
  period: 0.001                # s
reference:
  quantity: omega
  profile: {type: step, final: 1.0, start_time: 0.0}   # rad/s
controllers:
  - type: pid
    gains: {kp: 1.0, ki: 100.0, kd: 0.01, derivative_time_constant: 0.001, feedback: tach_voltage}
sweep:
  controllers.0.gains.ki: [100.0, 200.0, 400.0, 800.0]

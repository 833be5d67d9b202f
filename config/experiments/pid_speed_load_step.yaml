# Disturbance rejection of the Fig 10 PID speed loop: the paper's load torque T_L (eq 2), which
# its SMC section counts in d(t), as a step at the output shaft once the 1 rad/s step has
# settled. Gains of Fig 10 with k_i = 200 (the middle of its sweep); 10 kHz, a tenth of the
# 1 ms derivative filter, near the continuous loop the paper simulated.
# Load: 0.9 N m, half of Table 2's 1.8 N m continuous rating at the gear output. The gear may
# carry it continuously with margin for the acceleration torque the drive adds in the
# transient, and holding 1 rad/s against it takes R T_L/(eta n k) + n k omega = 2.1 + 1.4 V,
# far from the 12 V limit, so the recovery is the linear loop's and not the saturation's.
# The integral action returns the speed to the set-point; the angle the load costs is
# Delta u/(k_i k_tach) = R T_L/(eta n k k_i k_tach) (docs/analysis.md, "Load-step recovery").
name: pid_speed_load_step
description: PID speed loop (Fig 10 gains, k_i = 200) rejecting a 0.9 N m load step at the output shaft.
parameters: ../motor_sim.yaml
duration: 0.6                  # s
plant:
  period: 0.0001               # s, 10 kHz
reference:
  quantity: omega
  profile: {type: step, final: 1.0, start_time: 0.0}   # rad/s
controllers:
  - type: pid
    gains: {kp: 1.0, ki: 200.0, kd: 0.01, derivative_time_constant: 0.001, feedback: tach_voltage}
events:
  - {t: 0.3, kind: load_torque, step: 0.9}     # N m at the output shaft, opposing rotation
# The same run without the load (a 0 N m step) is the baseline: the deviation the load causes
# is the difference of the two, step by step, exactly 0 before the step.
sweep:
  events.0.step: [0.0, 0.9]    # N m

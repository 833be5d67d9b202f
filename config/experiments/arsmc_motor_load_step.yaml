# Disturbance rejection of the Figs 17/18 ARSMC on the real motor (arsmc_motor.yaml: 10 kHz,
# sat(s/phi), phi = 0.5 rad/s, 12 V limit): the load torque T_L that section 4 counts in d(t),
# as a step at the output shaft while the shaft tracks theta_d = sin t.
# Load: 0.9 N m, half of Table 2's 1.8 N m continuous rating at the gear output, as in
# pid_speed_load_step.yaml. Voltage-referred it is R T_L/(eta n k) = 2.1 V, well inside the
# switching gain k = 15.01 V that bounds the d(t) the law rejects (with the back-EMF's
# n k |omega| <= 1.4 V), so the sliding mode should hold; inside the boundary layer the law is
# linear with gain g = k_s + k/phi = 80 V s/rad and has no integral action, so a constant load
# leaves an offset e = d/(c g) of a few mrad rather than none.
# The step comes at t = 2 pi + pi/2 = 7.85 s (theta_d = 1 rad, the shaft at rest), one period
# of theta_d after the start-up transient has died out.
name: arsmc_motor_load_step
description: ARSMC of the geared DC motor (Figs 17-18) tracking sin t, rejecting a 0.9 N m load step at the output shaft.
parameters: ../motor_sim.yaml
duration: 16.0                 # s: one period of theta_d (2 pi s) after the step settles
plant:
  period: 0.0001               # s, 10 kHz, as arsmc_motor.yaml
  saturation_enabled: true
  voltage_max: 12.0            # V
  initial_position: 0.2        # rad
reference:
  quantity: theta
  profile: {type: sine, amplitude: 1.0, angular_frequency: 1.0}
controllers:
  - type: arsmc
    design: {voltage_referred: true, inertia_bounds: [0.5, 1.5]}
    gains: {c: 5.0, k_s: 50.0, gamma: 50.0, k: 15.01, boundary_layer: sat, boundary_width: 0.5, u_min: -12.0, u_max: 12.0}
events:
  - {t: 7.853981633974483, kind: load_torque, step: 0.9}   # N m at the output shaft
# The same run without the load (a 0 N m step) is the baseline: the deviation the load causes
# is the difference of the two, step by step, exactly 0 before the step.
sweep:
  events.0.step: [0.0, 0.9]    # N m

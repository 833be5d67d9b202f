# Physically consistent alternative: rotor friction from the no-load current, not from J/tau_m.
# Table 1 implies I_0 = I_N - T_N/k = 1.08 A - 17.4 mNm / 16.8 mNm/A = 0.0443 A. At the 6 V
# nominal voltage (an assumption: Table 1 does not list it) the no-load motor speed is
# w_0 = (6 - R I_0)/k = 348.9 rad/s (3332 rpm), so B = k I_0 / w_0 = 2.13e-6 N m s/rad.
# The paper's B = J/tau_m = 8.98e-5 double-counts: tau_m = R J/k^2 is already the back-EMF
# damping, and with it the unloaded motor at 6 V would draw 0.96 A of its 1.08 A nominal current.
motor_sim:
  ros__parameters:
    model_file: models/dc_motor.yaml
    period: 0.001
    substeps: 10
    timing_mode: lockstep
    voltage_max: 12.0
    saturation_enabled: true
    model:
      armature_resistance: 3.13
      armature_inductance: 0.000333
      torque_constant: 0.0168
      rotor_inertia: 0.00000132
      rotor_viscous_friction: 0.000002132465
      gear_ratio: 81.0
      gear_efficiency: 1.0
      load_inertia: 0.0
      load_viscous_friction: 0.0
      load_coulomb_friction: 0.0
      tach_constant: 1.0

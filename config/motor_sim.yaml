# The default plant: Maxon A-max 26 110961 with gearhead 110396 (paper Tables 1 and 2), read
# physically (docs/physics.md). The rotor's viscous friction comes from the no-load current, not
# from the paper's B = J/tau_m, which is the back-EMF damping itself (counting it again halves
# gain and time constant: config/motor_sim_double_damping.yaml). Open-loop: 0.718 rad/s per V at
# the output shaft, mechanical time constant 14.3 ms (the printed eqs (1)-(2), integrated as the
# paper's tools did, give 0.738 rad/s/V and 14.7 ms: config/motor_sim_paper_literal.yaml).
# ROS 2 parameter file: `motor_sim_node --ros-args --params-file config/motor_sim.yaml`.
# Paths are relative to this file's directory when used by servo-sim experiments.
#
# Table 1 implies I_0 = I_N - T_N/k = 1.08 A - 17.4 mNm / 16.8 mNm/A = 0.0443 A. At the 6 V
# nominal voltage (an assumption: Table 1 does not list it) the no-load motor speed is
# w_0 = (6 - R I_0)/k = 348.9 rad/s (3332 rpm), so B = k I_0 / w_0 = 2.13e-6 N m s/rad.
# The paper's B = J/tau_m = 8.98e-5 double-counts: tau_m = R J/k^2 is already the back-EMF
# damping, and with it the unloaded motor at 6 V would draw 0.96 A of its 1.08 A nominal current.
motor_sim:
  ros__parameters:
    model_file: models/dc_motor.yaml
    period: 0.001            # s
    substeps: 10
    timing_mode: lockstep
    voltage_max: 12.0        # V
    saturation_enabled: true
    model:
      armature_resistance: 3.13          # ohm
      armature_inductance: 0.000333      # H
      torque_constant: 0.0168            # N m/A (= back-EMF constant, V s/rad)
      rotor_inertia: 0.00000132          # kg m^2 (13.2 g cm^2)
      rotor_viscous_friction: 0.000002132465  # N m s/rad: k I_0 / w_0 (no-load current, 6 V)
      gear_ratio: 81.0                   # motor turns per output turn
      gear_efficiency: 1.0
      load_inertia: 0.0                  # kg m^2 at the output shaft
      load_viscous_friction: 0.0         # N m s/rad at the output shaft
      load_coulomb_friction: 0.0         # N m at the output shaft
      tach_constant: 1.0                 # V s/rad at the output shaft

# Plant parameters as in the paper (Table 1/2, Maxon A-max 26 110961 with gearhead 110396).
# ROS 2 parameter file: `motor_sim_node --ros-args --params-file config/motor_sim.yaml`.
# Paths are relative to this file's directory when used by servo-sim experiments.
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
      rotor_viscous_friction: 0.0000898  # N m s/rad: the paper's J/tau_m (printed as 0.898)
      gear_ratio: 81.0                   # motor turns per output turn
      gear_efficiency: 1.0
      load_inertia: 0.0                  # kg m^2 at the output shaft
      load_viscous_friction: 0.0         # N m s/rad at the output shaft
      load_coulomb_friction: 0.0         # N m at the output shaft
      tach_constant: 1.0                 # V s/rad at the output shaft

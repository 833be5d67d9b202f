# A reading kept for comparison, NOT the default: the gear on the physical side (output-shaft
# state, back-EMF k n omega) AND the paper's B = J_m/tau_m = 8.98e-5 N m s/rad as extra rotor
# friction. tau_m = R J_m/k^2 already is the back-EMF damping, so this counts it twice: half the
# physical motor's speed per volt (0.368 rad/s/V) and half its mechanical time constant (7.3 ms),
# and the unloaded motor at 6 V draws 0.96 A of its 1.08 A nominal current (docs/physics.md).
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
      rotor_viscous_friction: 0.0000898  # N m s/rad: the paper's J/tau_m (printed as 0.898), counted twice
      gear_ratio: 81.0                   # motor turns per output turn
      gear_efficiency: 1.0
      load_inertia: 0.0                  # kg m^2 at the output shaft
      load_viscous_friction: 0.0         # N m s/rad at the output shaft
      load_coulomb_friction: 0.0         # N m at the output shaft
      tach_constant: 1.0                 # V s/rad at the output shaft

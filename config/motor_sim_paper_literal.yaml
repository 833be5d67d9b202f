# The paper's eqs (1)-(2) exactly as printed (config/models/dc_motor_paper_literal.yaml): gear
# factor N2/N1 = 1/81 on both couplings, J = J_m and B = J_m/tau_m on the speed omega. A reading
# kept for comparison (REPORT.md "Readings of the motor"): 0.738 rad/s per V, 14.7 ms.
# Use with `parameters: ../motor_sim_paper_literal.yaml` in an experiment.
motor_sim:
  ros__parameters:
    model_file: models/dc_motor_paper_literal.yaml
    period: 0.001            # s
    substeps: 10
    timing_mode: lockstep
    voltage_max: 12.0        # V
    saturation_enabled: true
    model:
      armature_resistance: 3.13              # ohm
      armature_inductance: 0.000333          # H
      torque_constant: 0.0168                # N m/A = V s/rad
      gear_ratio: 0.012345679012345678       # N2/N1 as printed: 1/81
      gear_efficiency: 1.0
      load_inertia: 0.00000132               # kg m^2: J = J_m at omega
      load_viscous_friction: 0.0000898       # N m s/rad: B = J_m / tau_m at omega
      load_coulomb_friction: 0.0             # N m
      tach_constant: 1.0                     # V s/rad

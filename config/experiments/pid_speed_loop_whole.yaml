# Paper Fig 9 run as ONE bond graph: config/models/pid_speed_loop.yaml (op-amp PID + power
# amplifier + geared DC motor + tachogenerator) is the plant, with no controller node; the plant's
# command drives the loop's only control input, the speed reference as a tach voltage v_ref
# (1 V = 1 rad/s with the unit tachogenerator). Recorded like any run; the speed equals the
# loop's exact continuous step response (the linear loop is advanced by its matrix exponential).
name: pid_speed_loop_whole
description: Whole PID speed loop (Fig 9) as one bond graph, 1 rad/s reference step, k_i = 400.
parameters: ../motor_sim.yaml
model: ../models/pid_speed_loop.yaml
duration: 0.3              # s
plant:
  period: 0.001            # s
  saturation_enabled: false
  model:
    k_i: 400.0
source:
  voltage: {type: step, final: 1.0, start_time: 0.0}   # v_ref in V (the plant's command input)

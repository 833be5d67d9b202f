# Open-loop 6 V step on the paper's DC motor: the plant's own step response, 1 kHz, 0.3 s.
name: open_loop_step
description: 6 V terminal-voltage step at t = 0.01 s on the geared DC motor, no load.
parameters: ../motor_sim.yaml
duration: 0.3              # s
source:
  voltage: {type: step, final: 6.0, start_time: 0.01}   # V

# A controller designed with python-control, run as servo-sim's lti controller: C(s) is a PID
# with a filtered derivative, kp + ki/s + kd s/(tau s + 1) = (b2 s^2 + b1 s + b0)/(tau s^2 + s),
# here kp = 60 V/rad, ki = 20 V/(rad s), kd = 0.5 V s/rad, tau = 5 ms (examples/pid_design.ipynb
# designs and checks it). Position step of 1 rad on the geared DC motor, 12 V saturation.
name: lti_position
description: python-control PID (lti controller) on the geared DC motor, 1 rad position step.
parameters: ../motor_sim.yaml
duration: 1.0                  # s
plant:
  period: 0.001                # s
reference:
  quantity: theta
  profile: {type: step, final: 1.0, start_time: 0.0}   # rad
controllers:
  - type: lti
    gains:
      numerator: [0.8, 60.1, 20.0]       # kd + kp tau, kp + ki tau, ki
      denominator: [0.005, 1.0, 0.0]     # tau, 1, 0
      sample_time: 0.001                 # s: the plant period
      method: tustin
      feedback: theta
      u_min: -12.0
      u_max: 12.0
criteria:
  overshoot: {max: 10.0}
  saturation_time: {max: 0.25}

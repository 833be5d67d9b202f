# A law of one's own (state_feedback.py beside this file) as a servo-sim controller: a 1 rad
# position step of the geared DC motor, then a 0.5 N m load at the output shaft, which the
# integral removes. `servo-sim run` hosts the law in the controller node `custom_controller`;
# `--in-process` steps the same class in this process, with the same samples (docs/custom_controller.md).
name: custom_state_feedback
description: State feedback with integral action (examples/custom_controller), 1 rad step, load step.
parameters: ../../config/motor_sim.yaml
duration: 0.5                    # s
reference:
  quantity: theta
  profile: {type: step, final: 1.0, start_time: 0.0}     # rad
controllers:
  - type: custom
    law: "state_feedback:StateFeedback"   # module:ClassName
    path: .                                # the module's directory, relative to this file
    gains: {k_theta: 54.0, k_omega: 0.4, k_i: 540.0, u_max: 12.0}
events:
  - {t: 0.25, kind: load_torque, step: 0.5}                                  # N m from 0.25 s on
  - {t: 0.35, kind: parameter, node: custom_controller, name: k_i, value: 800.0}

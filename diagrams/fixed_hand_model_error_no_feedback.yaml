# Sec. 4, the control run: the same model error as fixed_hand_model_error.yaml
# (every link's centre of mass 7.0 cm further forward than the controllers'
# model says) with the balance compensator's sensor feedback switched off.
# The pattern is then played open loop, and the robot falls.
name: fixed_hand_model_error_no_feedback
description: "Sec. 4: the same model error with the sensor feedback off: the robot falls"
duration_s: 11.5
settle_s: 0.5
seed: 4
hand_command:
  kind: fixed
  moving: [r]
  emergency: {l: release, r: release}
walking:
  enabled: true
  start_s: 1.5  # standing lead: the LIPM needs almost no ZMP excursion to start swaying (0.4 mm)
  num_steps: 10
  step_length_m: 0.0
  first_swing: r
model_error:
  com_offset: [0.07, 0.0, 0.0]
compensator:
  feedback: false

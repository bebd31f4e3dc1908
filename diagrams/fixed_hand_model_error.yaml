# Sec. 4: the simulated robot differs from the controllers' model. Every
# link's centre of mass sits 7.0 cm further forward than the nominal model
# says, so the pattern (planned on the nominal model) presses the ZMP toward
# the toes. With the balance compensator's feedback the torso moves back and
# the robot completes the run; fixed_hand_model_error_no_feedback.yaml is the
# same run with the feedback switched off, and the robot falls.
name: fixed_hand_model_error
description: "Sec. 4: CoM 7.0 cm off the model; with sensor feedback the robot keeps stepping"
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
  feedback: true

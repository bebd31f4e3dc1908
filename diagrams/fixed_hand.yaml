# Paper Sec. 7.1, Fig. 5: the right hand is fixed at a world point in front of
# the robot while the robot steps in place, the torso swaying as walking needs.
name: fixed_hand
description: "Sec. 7.1: right hand fixed in world while the robot steps in place 10 times"
duration_s: 11.5
settle_s: 0.5
seed: 2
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
  period_s: 0.8
compensator:
  feedback: true

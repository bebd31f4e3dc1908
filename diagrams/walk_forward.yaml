# Closed-loop walking in the full Diagram: 10 steps forward with both hands
# commanded in world coordinates (they move with the walk at the body's pace).
name: walk_forward
description: "10 steps of 0.15 m forward, hands commanded in world to follow the walk"
duration_s: 11.5
settle_s: 0.5
seed: 3
hand_command:
  kind: linear
  velocity_m_s: [0.19, 0.0, 0.0]
  move_start_s: 1.5  # with the walk
  move_duration_s: 8.0
  moving: [l, r]
  emergency: {l: release, r: release}
walking:
  enabled: true
  start_s: 1.5  # standing lead: the LIPM needs almost no ZMP excursion to start swaying (0.4 mm)
  num_steps: 10
  step_length_m: 0.15
  first_swing: r
compensator:
  feedback: true

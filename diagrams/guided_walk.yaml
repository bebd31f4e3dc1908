# Paper Sec. 7.3, Fig. 7: a person leads the robot by its right hand. The
# hand command is the admittance of the tared right wrist force (the hand
# moves at f / B_t and turns at τ / B_r); the planner walks the body after
# the hand, and the compensator holds the hand at the command in world, so
# the torso's sway is not passed on to the person.
name: guided_walk
description: "Sec. 7.3, Fig. 7: a person leads the right hand 2 m forward, around a 90° left turn, 1 m on; the hand held in world"
duration_s: 36.0
settle_s: 0.5
seed: 17
hand_command:
  emergency: {l: release, r: release}
walking:
  enabled: true
  period_s: 0.8
planner:
  predictor: filtered
compensator:
  feedback: true
guided:
  side: r
  hand_held_in: world
  # The person's path: minimum-jerk along 2 m + a 0.4 m-radius quarter arc
  # + 1 m (3.63 m), peak 0.25 m/s (mean 0.13 m/s), from t = 2 s to 29.2 s
  # on the person's own clock, which slows while the arm pulls harder than
  # 10 N and stops at 25 N (the person waits for the robot); the run leaves
  # them some seconds to wait.
  forward_m: 2.0
  turn_deg: 90.0
  turn_radius_m: 0.4
  then_m: 1.0
  peak_speed_m_s: 0.25
  start_s: 2.0
  yield_force_n: 10.0
  stop_force_n: 25.0

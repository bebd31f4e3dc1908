# Paper Sec. 7.1: the real H7's links are not rigid, and its hand, fixed in
# world while the robot stepped under the whole system, oscillated by
# 20-30 mm. Here the simulated robot has an unactuated pitch and roll
# spring-damper at each hip, in series with the legs, which the encoders do
# not see (only the IMU and the foot F/T feel it); the controllers' model
# stays rigid. The same run as fixed_hand. The stiffness is the one at which
# the hand, with the feedback, oscillates by the paper's 20-30 mm; without
# the feedback this robot falls. The README's scenario table gives both.
name: fixed_hand_flexible
description: "Sec. 7.1: a compliant robot (spring-dampers at the hips) steps in place with the right hand fixed"
duration_s: 11.5
settle_s: 0.5
seed: 2
hand_command:
  kind: fixed
  moving: [r]
  emergency: {l: release, r: release}
walking:
  enabled: true
  start_s: 1.5
  num_steps: 10
  step_length_m: 0.0
  first_swing: r
  period_s: 0.8
model_error:
  flex: {stiffness: 6000.0, damping: 40.0}  # N·m/rad and N·m·s/rad per joint
compensator:
  feedback: true

# Standing still under the PD servos while the right hand traces a circle
# in the world y-z plane, driven by the Eq. 7 arm IK at 1 kHz.
name: stand
description: "standing, the right hand tracing a 5 cm-radius circle in world by arm IK"
duration_s: 5.0
settle_s: 0.5
seed: 1
hand_command:
  kind: circle
  moving: [r]
  radius_m: 0.05
  period_s: 2.5
  emergency: {l: release, r: release}
compensator:
  feedback: true
recording:
  enabled: true
  frame_rate_hz: 30.0

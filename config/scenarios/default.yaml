# The demo's scenario (`cubreach demo`): a red ball on the table, within reach of the right
# hand and in view of both eyes with the head pose the robot babbles with (robot.head_deg).
# Every key and its default: docs/sim.md. Positions in the world frame (x forward, y left, z up,
# origin on the floor at the pole), metres; joint angles in degrees, board order.
name: default
description: Red ball on the table in front of the right hand; the head looks at the workspace.
seed: 1

robot:
  root_position: [-0.026, 0.0, 0.5976]   # iCub_SIM's root height above the floor
  torso_locked: true
  torso_deg: [0, 0, 0]                   # yaw, roll, pitch
  right_arm_deg: [-5, 85, 45, 95, -25, -35, 5]
  head_deg: [-32, 0, -16, -25, 0, 11]    # neck pitch, roll, yaw, eyes tilt, version, vergence
  markers:                               # on the right hand, hand frame [m]
    - {name: palm, colour: green, position: [0.0, 0.0, -0.003]}
    - {name: back, colour: blue, position: [-0.01, 0.0, -0.047]}
    - {name: fingertips, colour: yellow, position: [0.08, 0.0, -0.042]}
    - {name: thumb_side, colour: cyan, position: [0.0, -0.038, -0.025]}
    - {name: little_side, colour: magenta, position: [0.02, 0.034, -0.042]}

table:
  enabled: true
  top_centre: [0.45, 0.0, 0.55]
  top_size: [0.6, 1.0]

ball:
  colour: red
  radius: 0.04
  position: [0.25, -0.10, 0.59]          # resting on the table top
  mass: 0.05

cameras:
  width: 320
  height: 240                            # fx = fy = 257.34, cx = 160, cy = 120
  rate_hz: 30
  noise_stddev: 0

# A chessboard held still in front of the robot while the head looks at it from 16 postures,
# for `cubreach calibrate eye-head` (docs/calibration.md): the neck and the eyes both move, each
# posture held 1 s (the head's boards move at 40 deg/s), the eyes at 10 Hz.
#
#   cubreach sim --scenario config/scenarios/eye-head-calibration.yaml --duration 16 --record DIR
#   cubreach calibrate eye-head --dir DIR --board 9x6 --square 0.02 [--calibration stereo.yml]
name: eye-head-calibration
description: A chessboard held still while the head looks at it from 16 postures.

robot:
  head_deg: [-10, 0, 0, 0, 0, 6]

table: {enabled: false}
ball: {enabled: false}

cameras:
  rate_hz: 10

calibration_board:
  enabled: true
  inner_corners: [9, 6]
  square_m: 0.02
  margin_m: 0.02
  hold_s: 1.0
  poses:
    - {position: [0.488, 0.0, 0.856], rotation_deg: [80, 0, -90]}   # facing the eyes, 0.45 m
  head_poses_deg:                  # neck pitch, roll, yaw, eyes tilt, version, vergence
    - [-8.3, 2.9, 5.3, 6.2, 3.4, 9.4]
    - [-16.6, -0.4, 8.0, 2.1, 5.6, 2.9]
    - [-10.4, -3.0, 0.8, 1.0, -6.8, 3.7]
    - [-13.1, 5.0, 4.8, -4.8, 4.2, 3.1]
    - [-8.4, -4.5, -9.0, 5.2, -4.1, 3.7]
    - [-3.2, 4.5, -3.8, 6.5, 0.5, 7.4]
    - [-14.1, 5.3, 3.4, 6.5, 5.5, 4.4]
    - [-11.9, -4.0, -6.4, -6.1, -2.8, 6.8]
    - [-17.0, 2.1, -2.9, -2.7, 4.5, 5.8]
    - [-12.6, -0.2, 3.7, -6.2, 6.7, 2.2]
    - [-6.5, 4.1, -8.7, 4.0, -1.9, 6.6]
    - [-16.9, -5.4, -5.7, 6.4, -4.2, 8.0]
    - [-4.0, 5.3, -2.8, -2.0, 0.3, 8.2]
    - [-15.5, 3.0, 5.4, 5.0, -6.5, 9.6]
    - [-15.7, -1.9, 2.0, 5.9, -2.2, 9.4]
    - [-9.4, -2.3, -3.3, -4.5, -5.9, 3.2]

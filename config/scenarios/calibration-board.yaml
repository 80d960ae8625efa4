# A chessboard held in front of the eyes at 18 poses, for `cubreach camera calibrate`
# (docs/cameras.md, Calibration). The board (9 x 6 inner corners, 20 mm squares) is drawn only:
# it takes no part in the physics. Its poses spread it over both images, near (0.34 m from the
# eyes) and far (0.46 m), tilted up to 28 degrees about two axes and turned about its normal.
#
#   cubreach sim --scenario config/scenarios/calibration-board.yaml --duration 5.4 --record DIR
#   cubreach camera calibrate --dir DIR --board 9x6 --square 0.02 --out stereo.yml
name: calibration-board
description: A chessboard moved through 18 poses in front of the eyes, for stereo calibration.

robot:
  head_deg: [-10, 0, 0, 0, 0, 6]   # looking ahead and a little down, the eyes converging 6 deg

table: {enabled: false}
ball: {enabled: false}

cameras:
  rate_hz: 10                      # three pairs at each pose

calibration_board:
  enabled: true
  inner_corners: [9, 6]
  square_m: 0.02
  margin_m: 0.02
  hold_s: 0.3
  poses:
    - {position: [0.380, 0.000, 0.875], rotation_deg: [8.8, -65.0, -12.4]}
    - {position: [0.387, 0.065, 0.915], rotation_deg: [85.7, 16.8, -98.3]}
    - {position: [0.387, -0.065, 0.915], rotation_deg: [55.0, -3.5, -110.9]}
    - {position: [0.373, 0.065, 0.835], rotation_deg: [67.8, -10.2, -116.0]}
    - {position: [0.373, -0.065, 0.835], rotation_deg: [98.9, -5.7, -89.5]}
    - {position: [0.389, 0.000, 0.922], rotation_deg: [59.3, -16.5, -89.1]}
    - {position: [0.372, 0.000, 0.828], rotation_deg: [81.4, -8.8, -102.3]}
    - {position: [0.380, 0.071, 0.875], rotation_deg: [56.1, -11.1, -100.0]}
    - {position: [0.380, -0.071, 0.875], rotation_deg: [71.1, -4.7, -60.5]}
    - {position: [0.499, 0.000, 0.854], rotation_deg: [-56.7, -69.2, 45.9]}
    - {position: [0.508, 0.087, 0.909], rotation_deg: [91.8, 5.0, -113.4]}
    - {position: [0.508, -0.087, 0.909], rotation_deg: [97.2, -17.7, -89.1]}
    - {position: [0.489, 0.087, 0.800], rotation_deg: [100.5, 10.0, -65.2]}
    - {position: [0.489, -0.087, 0.800], rotation_deg: [66.7, -8.7, -114.8]}
    - {position: [0.510, 0.000, 0.918], rotation_deg: [87.1, 0.3, -78.9]}
    - {position: [0.487, 0.000, 0.791], rotation_deg: [73.8, -0.9, -81.0]}
    - {position: [0.499, 0.097, 0.854], rotation_deg: [85.1, -9.3, -111.9]}
    - {position: [0.499, -0.097, 0.854], rotation_deg: [103.6, -14.4, -114.0]}

%YAML:1.0
---
calibration_time: "Sun 10 Feb 2013 12:36:54 PM CET"
nframes: 10
image_width: 640
image_height: 480
board_width: 9
board_height: 6
square_size: 50.
aspectRatio: 1.
flags: 2
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.3590117051349637e+02, 0., 3.4227429926016583e+02, 0.,
       5.3590117051349637e+02, 2.3557560607943688e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -2.6643160504407053e-01, -3.8505157094339923e-02,
       1.7844993008597117e-03, -2.8191151714114867e-04,
       1.4286342334385466e-01 ]
avg_reprojection_error: 3.9259098975581616e-01

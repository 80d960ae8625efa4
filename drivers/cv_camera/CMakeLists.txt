# Camera backends on OpenCV (docs/cameras.md): `opencv`, two cv::VideoCapture devices (V4L2 on
# the robot PC), and `files`, stereo pairs recorded as PNG files, replayed at a rate. Their
# intrinsics load from OpenCV calibration files (vision/calibration_io.h).
cubreach_add_library(cv_camera
  SOURCES calibration.cc files_stereo_camera.cc opencv_stereo_camera.cc
  PUBLIC_DEPS cubreach::core cubreach::rt cubreach::hal opencv_core fmt::fmt
  PRIVATE_DEPS cubreach::vision opencv_imgcodecs opencv_videoio)

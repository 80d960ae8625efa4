# Camera backends on OpenCV (docs/cameras.md): `opencv`, two cv::VideoCapture devices (V4L2 on
# the robot PC), and `files`, stereo pairs recorded as PNG files, replayed at a rate. Their
# intrinsics load from OpenCV calibration files (calibration_file.h).
cubreach_add_library(cv_camera
  SOURCES calibration.cc calibration_file.cc files_stereo_camera.cc opencv_stereo_camera.cc
  PUBLIC_DEPS cubreach::core cubreach::rt cubreach::hal Eigen3::Eigen opencv_core fmt::fmt
  PRIVATE_DEPS cubreach::vision opencv_imgcodecs opencv_videoio)

# The OpenCV camera backends (drivers/cv_camera): `files` on PNG pairs written here, `opencv`
# on OpenCV's image-sequence source (the same capture code a V4L2 device goes through, from
# VideoCapture up) and on a device that is not there (ctest label `camera`).
cubreach_add_test(cv_camera_tests LABELS camera timing
  SOURCES cv_camera_test.cc
  DEPS cubreach::cv_camera cubreach::vision opencv_imgcodecs
  TIMEOUT 60)

# The calibration files the `opencv` and `files` backends read.
cubreach_add_test(cv_camera_calibration_tests LABELS camera
  SOURCES calibration_file_test.cc
  DEPS cubreach::cv_camera cubreach::vision opencv_core
  TIMEOUT 60)

# `cubreach camera grab --config` as a process (label apps: it needs the whole command line).
if(TARGET cubreach)
  cubreach_add_test(camera_grab_verb_tests LABELS apps
    SOURCES camera_grab_verb_test.cc
    DEPS cubreach::core fmt::fmt opencv_core opencv_imgcodecs
    TIMEOUT 120)
  add_dependencies(camera_grab_verb_tests cubreach)
endif()

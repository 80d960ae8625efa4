# The OpenCV camera backends (drivers/cv_camera): `files` on PNG pairs written here, `opencv`
# on OpenCV's image-sequence source (the same capture code a V4L2 device goes through, from
# VideoCapture up) and on a device that is not there (ctest label `camera`).
cubreach_add_test(cv_camera_tests LABELS camera
  SOURCES cv_camera_test.cc
  DEPS cubreach::cv_camera cubreach::vision opencv_imgcodecs
  TIMEOUT 60)

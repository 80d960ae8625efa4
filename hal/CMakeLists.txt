# hal: the hardware abstraction layer — interfaces only (JointGroup, StereoCamera, Robot) and
# the registry where backends put themselves. hal/fake is the fake backend for unit tests.
cubreach_add_library(hal
  SOURCES hal.cc
  PUBLIC_DEPS cubreach::core cubreach::rt opencv_core)

cubreach_add_library(hal_fake
  SOURCES fake/fake_robot.cc
  PUBLIC_DEPS cubreach::hal)

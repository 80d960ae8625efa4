cubreach_add_test(hal_tests LABELS hal
  SOURCES registry_test.cc fake_robot_test.cc
  DEPS cubreach::hal cubreach::hal_fake)

cubreach_add_test(kinematics_tests LABELS kinematics
  SOURCES dh_chain_test.cc icub_test.cc camera_test.cc
  DEPS cubreach::kinematics)

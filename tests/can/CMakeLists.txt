# CAN tests (ctest label `can`). The pure ones are ordinary GoogleTest executables; those that
# need vcan run through tests/vcan/run-in-uml.sh, one ctest entry per executable (booting the
# user-mode kernel costs seconds, so not once per test case).
cubreach_add_test(can_unit_tests LABELS can
  SOURCES codec_test.cc socketcan_pure_test.cc bus_config_test.cc virtual_board_test.cc
  DEPS cubreach::drivers cubreach_app_common
  TIMEOUT 120)

# Application-level tests: the installed package is usable from another project, and the CLI
# behaves as documented.
add_test(NAME apps.install_and_find_package
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(apps.install_and_find_package PROPERTIES LABELS apps TIMEOUT 600)

add_test(NAME apps.config_check_reports_file_line_key
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/config_check_test.sh $<TARGET_FILE:cubreach> ${PROJECT_SOURCE_DIR})
set_tests_properties(apps.config_check_reports_file_line_key PROPERTIES LABELS apps TIMEOUT 60)

# The main job, small (about two minutes in a release build; too slow under the sanitizers).
if(NOT CUBREACH_SANITIZE)
  add_test(NAME apps.demo_quick
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/demo_quick_test.sh $<TARGET_FILE:cubreach>)
  set_tests_properties(apps.demo_quick PROPERTIES LABELS "apps;control;slow" TIMEOUT 900)
  # Two workspace tiles learnt (about two minutes): a ball only the second reaches is reached.
  add_test(NAME apps.demo_tiles
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/demo_tiles_test.sh $<TARGET_FILE:cubreach>)
  set_tests_properties(apps.demo_tiles PROPERTIES LABELS "apps;control;slow" TIMEOUT 900)
  # The left arm's base tile learnt (about a minute): a ball on the left of the table reached.
  add_test(NAME apps.demo_left_arm
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/demo_left_arm_test.sh $<TARGET_FILE:cubreach>)
  set_tests_properties(apps.demo_left_arm PROPERTIES LABELS "apps;control;slow" TIMEOUT 900)
endif()

# `cubreach report RUN_DIR` run as a process on folders written by the demo's writers.
cubreach_add_test(report_tests LABELS apps
  SOURCES report_verb_test.cc recording_report_test.cc
  DEPS cubreach_demo cubreachd_core)
add_dependencies(report_tests cubreach)

# `cubreach camera calibrate` on the simulator's calibration-board recording: the renderer's
# intrinsics and the eyes' baseline recovered.
cubreach_add_test(camera_calibrate_tests LABELS apps vision
  SOURCES camera_calibrate_test.cc
  DEPS cubreach::sim cubreach::cv_camera nlohmann_json::nlohmann_json)
add_dependencies(camera_calibrate_tests cubreach)

# `cubreach bringup check` on the in-process simulator (the CAN side through vcan:
# tests/daemon/bringup_check_vcan_test.cc).
cubreach_add_test(bringup_check_tests LABELS apps
  SOURCES bringup_check_test.cc)
add_dependencies(bringup_check_tests cubreach)

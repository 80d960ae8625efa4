# dds: the daemon's ROS 2 side over Cyclone DDS. The listener is the tests' independent
# subscriber: its own IDL (listener_types.idl), Cyclone's C API, no code of the daemon's.
idlc_generate(TARGET ros_listener_types FILES listener_types.idl DEFAULT_EXTENSIBILITY final
              NO_TYPE_INFO)
add_executable(ros_listener ros_listener.cc)
target_link_libraries(ros_listener PRIVATE ros_listener_types CycloneDDS::ddsc
                      nlohmann_json::nlohmann_json cubreach_build_options)
set_target_properties(ros_listener PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)

cubreach_add_test(dds_tests LABELS dds
  SOURCES dds_config_test.cc cdr_identity_test.cc
  DEPS cubreach::dds cubreach::ros2 cubreach_app_common)

# cubreachd publishing to the listener, both as processes (loopback only).
cubreach_add_test(daemon_dds_tests LABELS dds daemon TIMEOUT 180
  SOURCES daemon_dds_test.cc
  DEPS cubreachd_core)
add_dependencies(daemon_dds_tests cubreachd ros_listener)

# The `dds` camera backend and its publisher in one process (drivers/dds_camera; loopback).
cubreach_add_test(dds_camera_tests LABELS dds camera TIMEOUT 120
  SOURCES dds_camera_test.cc
  DEPS cubreach::dds_camera cubreach::ros2)

# `cubreach sim --dds` as a process, its eyes through the `dds` camera here (loopback).
cubreach_add_test(sim_dds_camera_tests LABELS dds camera sim TIMEOUT 180
  SOURCES sim_dds_camera_test.cc
  DEPS cubreach::dds_camera opencv_imgcodecs)
add_dependencies(sim_dds_camera_tests cubreach)

# cubreachd with the `dds` cameras on `cubreach sim --dds`, both as processes (loopback).
cubreach_add_test(daemon_dds_camera_tests LABELS dds daemon camera sim TIMEOUT 300
  SOURCES daemon_dds_camera_test.cc
  DEPS cubreachd_core cubreach::dds_camera)
add_dependencies(daemon_dds_camera_tests cubreachd cubreach)

cubreach_add_test(daemon_tests LABELS daemon
  SOURCES protocol_test.cc control_socket_test.cc systemd_notify_test.cc supervisor_test.cc
          daemon_cycle_test.cc reload_test.cc recording_test.cc reach_target_test.cc
          status_json_test.cc model_store_test.cc joint_trajectory_test.cc
  DEPS cubreachd_core cubreach::hal_fake cubreach_test_allocation_counter)

# The vision thread on its own (VisionWorker): the fake backend's cameras, synthetic balls.
cubreach_add_test(vision_worker_tests LABELS daemon
  SOURCES vision_worker_test.cc
  DEPS cubreachd_core cubreach::hal_fake cubreach_vision_synthetic)

# cubreachd itself as a process: signals, the control socket, systemd's notify socket.
cubreach_add_test(cubreachd_process_tests LABELS daemon TIMEOUT 120
  SOURCES cubreachd_process_test.cc
  DEPS cubreachd_core)
add_dependencies(cubreachd_process_tests cubreachd cubreach)

# cubreachd and cubreach as processes: recording through the control socket, the report of it.
cubreach_add_test(daemon_process_tests LABELS daemon
  SOURCES daemon_process_test.cc
  DEPS cubreachd_core cubreach::hal_fake)
add_dependencies(daemon_process_tests cubreachd cubreach)

# cubreachd on the simulator, as a process: babble, train, track and reach through the socket.
cubreach_add_test(daemon_sim_process_tests LABELS daemon sim slow TIMEOUT 600
  SOURCES sim_activities_process_test.cc
  DEPS cubreachd_core cubreach::sim)
add_dependencies(daemon_sim_process_tests cubreachd cubreach ros_listener)

# The simulated robot PC through vcan (user-mode Linux, tests/vcan/run-in-uml.sh): `cubreach
# sim --can --shm`, cubreachd on config/icub-sim-vcan.yaml, `cubreach ctl`, the `shm` camera,
# and the FAULT when the simulator is killed. Its config check also runs on the host.
if(COMMAND cubreach_add_vcan_test AND TARGET cubreach_sim AND TARGET cubreach_shm_camera)
  set(CUBREACH_VCAN_RUNNER ${PROJECT_SOURCE_DIR}/tests/vcan/run-in-uml.sh)  # set in tests/can
  cubreach_add_vcan_test(daemon_sim_vcan_tests
    SOURCES sim_vcan_test.cc
    DEPS cubreachd_core cubreach::shm_camera
    HOST_ONLY_FILTER "SimVcanConfig.*"
    TIMEOUT 900)
  add_dependencies(daemon_sim_vcan_tests cubreachd cubreach)
  set_tests_properties(daemon_sim_vcan_tests PROPERTIES LABELS "can;vcan;daemon")
endif()

# As daemon_sim_vcan_tests, with the eyes over DDS (`cubreach sim --can … --dds`, the `dds`
# camera backend; the guest's loopback): babble, train, track and reach.
if(COMMAND cubreach_add_vcan_test AND TARGET cubreach_sim AND TARGET cubreach_dds_camera)
  cubreach_add_vcan_test(daemon_sim_vcan_dds_tests
    SOURCES sim_vcan_dds_test.cc
    DEPS cubreachd_core
    TIMEOUT 900)
  add_dependencies(daemon_sim_vcan_dds_tests cubreachd cubreach)
  if(TEST daemon_sim_vcan_dds_tests)  # not registered in an AddressSanitizer build
    set_tests_properties(daemon_sim_vcan_dds_tests PROPERTIES LABELS "can;vcan;daemon;camera")
  endif()
endif()

# config/icub.yaml, the robot PC's config, on the simulator's boards of the same file through
# vcan0..vcan2 (user-mode Linux): babble, train and reach.
if(COMMAND cubreach_add_vcan_test AND TARGET cubreach_sim AND TARGET cubreach_shm_camera)
  cubreach_add_vcan_test(daemon_icub_config_vcan_tests
    SOURCES icub_config_vcan_test.cc
    DEPS cubreachd_core
    IFACES "vcan0 vcan1 vcan2"
    TIMEOUT 1200)
  add_dependencies(daemon_icub_config_vcan_tests cubreachd cubreach)
  if(TEST daemon_icub_config_vcan_tests)  # not registered in an AddressSanitizer build
    set_tests_properties(daemon_icub_config_vcan_tests PROPERTIES LABELS "can;vcan;daemon")
  endif()
endif()

# `cubreach bringup check` on the simulator's boards through vcan (user-mode Linux): every
# step passes, a board the bus lacks and an encoder of the wrong sign fail, naming them.
if(COMMAND cubreach_add_vcan_test AND TARGET cubreach_sim AND TARGET cubreach)
  cubreach_add_vcan_test(bringup_check_vcan_tests
    SOURCES bringup_check_vcan_test.cc
    TIMEOUT 600)
  add_dependencies(bringup_check_vcan_tests cubreach)
  if(TEST bringup_check_vcan_tests)  # not registered in an AddressSanitizer build
    set_tests_properties(bringup_check_vcan_tests PROPERTIES LABELS "can;vcan;apps")
  endif()
endif()

# The daemon's cycle driving the `can` backend's lifecycle: a board silenced and restored
# rejoins only on `hold`, without a set-point jump. Through vcan (user-mode Linux) and, on the
# host and under ASan, through the in-process MemoryBus.
if(COMMAND cubreach_add_vcan_test)
  cubreach_add_vcan_test(daemon_can_lifecycle_tests
    SOURCES can_lifecycle_test.cc
    DEPS cubreachd_core cubreach::drivers cubreach::hal_fake
    FILTER "Vcan*"
    HOST_ONLY_FILTER "Memory/*"
    TIMEOUT 120)
  set_tests_properties(daemon_can_lifecycle_tests PROPERTIES LABELS "can;vcan;daemon")
  add_test(NAME daemon_can_lifecycle_memory_tests
           COMMAND daemon_can_lifecycle_tests --gtest_color=no --gtest_filter=Memory/*)
  set_tests_properties(daemon_can_lifecycle_memory_tests PROPERTIES LABELS "daemon;can" TIMEOUT 120
                       RUN_SERIAL TRUE WORKING_DIRECTORY ${PROJECT_BINARY_DIR}
                       FAIL_REGULAR_EXPRESSION "${CUBREACH_NO_TEST_RAN}")
endif()

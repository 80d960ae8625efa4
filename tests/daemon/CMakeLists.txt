cubreach_add_test(daemon_tests LABELS daemon
  SOURCES protocol_test.cc control_socket_test.cc systemd_notify_test.cc supervisor_test.cc
          daemon_cycle_test.cc recording_test.cc
  DEPS cubreachd_core cubreach::hal_fake cubreach_test_allocation_counter)


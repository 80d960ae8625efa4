cubreach_add_test(rt_tests LABELS rt timing
  SOURCES loop_test.cc spsc_ring_test.cc triple_buffer_test.cc timing_stats_test.cc
          event_log_test.cc rt_setup_test.cc recorder_test.cc
  DEPS cubreach::rt cubreach_test_allocation_counter)

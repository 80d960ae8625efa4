# rt: the fixed-rate loop, real-time set-up, lock-free exchange, timing statistics and the
# per-cycle recorder.
cubreach_add_library(rt
  SOURCES loop.cc rt_setup.cc timing_stats.cc event_log.cc recorder.cc
  PUBLIC_DEPS cubreach::core Threads::Threads)

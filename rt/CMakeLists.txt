# rt: the fixed-rate loop, real-time set-up, lock-free exchange and timing statistics.
cubreach_add_library(rt
  SOURCES loop.cc rt_setup.cc timing_stats.cc event_log.cc
  PUBLIC_DEPS cubreach::core Threads::Threads)

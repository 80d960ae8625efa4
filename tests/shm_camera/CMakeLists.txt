# The shared-memory frame ring (drivers/shm_camera): real POSIX shared memory, writers in this
# process and in forked children (ctest label `camera`).
cubreach_add_test(shm_camera_tests LABELS camera timing
  SOURCES shm_camera_test.cc
  DEPS cubreach::shm_camera
  TIMEOUT 60)

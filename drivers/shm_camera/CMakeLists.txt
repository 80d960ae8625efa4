# The shared-memory stereo frame ring: its writer (the simulator's) and the `shm` camera
# backend that reads it (docs/shm-camera.md).
cubreach_add_library(shm_camera
  SOURCES frame_ring.cc shm_frame_publisher.cc shm_stereo_camera.cc
  PUBLIC_DEPS cubreach::core cubreach::rt cubreach::hal opencv_core Threads::Threads fmt::fmt
  PRIVATE_DEPS rt)

# The `dds` camera backend and its publisher: a stereo pair as two sensor_msgs/Image topics on
# the ROS 2 graph (Cyclone DDS, dds/), so that the cameras can be served by another computer
# (the iCub's head) and the vision run on the robot PC (docs/dds.md).
cubreach_add_library(dds_camera
  SOURCES dds_frame_publisher.cc dds_stereo_camera.cc
  PUBLIC_DEPS cubreach::core cubreach::rt cubreach::hal cubreach::dds opencv_core fmt::fmt
  PRIVATE_DEPS cubreach::ros2 cubreach::cv_camera opencv_imgproc spdlog::spdlog)

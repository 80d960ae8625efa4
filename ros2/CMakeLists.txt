# ros2: the ROS 2 messages cubreach exchanges, their CDR bytes, type names and hashes, and MCAP
# files — no DDS and no ROS 2 needed (docs/ros2.md).
find_package(ZLIB REQUIRED)
cubreach_add_library(ros2
  SOURCES messages.cc cdr.cc message_types.cc mcap_writer.cc mcap_reader.cc
  PUBLIC_DEPS cubreach::rt
  PRIVATE_DEPS ZLIB::ZLIB fmt::fmt)

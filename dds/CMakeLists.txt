# dds: the daemon's side of ROS 2 over Cyclone DDS — the participant, ROS 2-shaped endpoints and
# the message types, generated from ros_types.idl by Cyclone's idlc (final, no type
# information: what rmw_cyclonedds puts on the wire; docs/dds.md). The generated C is compiled
# into this library once; its header is found as "ros_types.h".
idlc_generate(TARGET cubreach_dds_types FILES ros_types.idl DEFAULT_EXTENSIBILITY final
              NO_TYPE_INFO)
cubreach_add_library(dds
  SOURCES dds_config.cc participant.cc ${CMAKE_CURRENT_BINARY_DIR}/ros_types.c
  PUBLIC_DEPS cubreach::core CycloneDDS::ddsc)
add_dependencies(cubreach_dds cubreach_dds_types_generate)
target_include_directories(cubreach_dds PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/cubreach/dds>)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ros_types.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/cubreach/dds)

# drivers: SocketCAN (socketcan/), the iCub CAN protocol, the `can` and `replay` HAL backends
# and the virtual iCub boards (icub_can/); the camera backends shm_camera/, cv_camera/ and
# dds_camera/ (after cv_camera: it takes its calibration files).
cubreach_add_library(drivers
  SOURCES
    socketcan/error_frame.cc
    socketcan/raw_socket.cc
    socketcan/memory_bus.cc
    socketcan/candump_log.cc
    socketcan/recorder.cc
    socketcan/replay_bus.cc
    icub_can/codec.cc
    icub_can/bus_config.cc
    icub_can/bus_load.cc
    icub_can/host_bus.cc
    icub_can/can_backend.cc
    icub_can/virtual_board.cc
    icub_can/virtual_board_server.cc
    icub_can/discovery.cc
    icub_can/describe.cc
  PUBLIC_DEPS cubreach::core cubreach::rt cubreach::hal Threads::Threads fmt::fmt)

add_subdirectory(shm_camera)
add_subdirectory(cv_camera)
add_subdirectory(dds_camera)

# apps: the `cubreach` command line (verbs) and the `cubreachd` daemon.
add_library(cubreach_app_common STATIC common/daemon_config.cc common/demo_config.cc)
target_include_directories(cubreach_app_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cubreach_app_common PUBLIC cubreach::core cubreach::rt cubreach::hal
                      cubreach::hal_fake cubreach::dds PRIVATE cubreach_build_options)
# The module libraries, as they exist.
foreach(module kinematics drivers shm_camera cv_camera dds_camera vision control sim)
  if(TARGET cubreach_${module})
    target_link_libraries(cubreach_app_common PUBLIC cubreach::${module})
  endif()
endforeach()

# --- demo (issue 7): the experiment on the simulator (colour learning, the lock-step rig with
# vision in the loop, reach episodes measured against ground truth), its configuration and the
# run report. Used by `cubreach demo`, its tests and bench/reach.
add_library(cubreach_demo STATIC common/reach_session.cc common/report.cc
            common/recording_report.cc common/decimate.cc common/workspace_tiles.cc)
target_include_directories(cubreach_demo PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cubreach_demo PUBLIC cubreach_app_common cubreach::control cubreach::sim
                      cubreach::vision cubreach::ros2
                      nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs
                      PRIVATE cubreach_build_options)
# --- end demo

# Each module's verbs live in cubreach/<module>_verbs.cc (declared in cubreach/verbs.h).
add_executable(cubreach
  cubreach/main.cc
  cubreach/config_verbs.cc
  cubreach/demo_verb.cc
  cubreach/anfis_verbs.cc
  cubreach/vision_verbs.cc
  cubreach/sim_verbs.cc
  cubreach/ctl_verb.cc
  cubreach/can_verbs.cc
  cubreach/report_verb.cc
  cubreach/camera_verbs.cc
  cubreach/calibrate_verbs.cc
  cubreach/bringup_verbs.cc
  cubreach/hold_loop.cc
  cubreach/record_head_verb.cc)
# highgui: `vision learn-color --camera` lets the region be drawn in a window (cv::selectROI).
target_link_libraries(cubreach PRIVATE cubreach_demo cubreach_app_common cubreachd_core CLI11::CLI11
                      opencv_highgui cubreach_build_options)

# The daemon's parts (control socket and protocol, systemd notification, the supervisor and
# the cycle with its fault monitor), also used by `cubreach ctl` and the tests.
add_library(cubreachd_core STATIC
  cubreachd/protocol.cc
  cubreachd/control_socket.cc
  cubreachd/systemd_notify.cc
  cubreachd/supervisor.cc
  cubreachd/daemon_cycle.cc
  cubreachd/status_json.cc
  cubreachd/reload.cc
  cubreachd/recording.cc
  cubreachd/activities.cc
  cubreachd/model_store.cc
  cubreachd/vision_worker.cc
  cubreachd/reach_target.cc
  cubreachd/sim_ball.cc
  cubreachd/dds_publisher.cc
  cubreachd/image_publisher.cc
  cubreachd/dds_commands.cc
  cubreachd/joint_trajectory.cc
  cubreachd/mcap_recording.cc)
target_include_directories(cubreachd_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cubreachd_core PUBLIC cubreach::core cubreach::rt cubreach::hal
                      cubreach::control cubreach::vision cubreach_app_common cubreach::dds
                      cubreach::dds_camera
                      cubreach::ros2 nlohmann_json::nlohmann_json PRIVATE PkgConfig::SYSTEMD cubreach_build_options)

add_executable(cubreachd cubreachd/main.cc)
target_link_libraries(cubreachd PRIVATE cubreachd_core cubreach_app_common CLI11::CLI11
                      cubreach_build_options)

install(TARGETS cubreach cubreachd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The systemd unit, its paths filled in at install time for the prefix installed to (so that
# `cmake --install build --prefix P` gives ExecStart=P/bin/cubreachd). The example configs go
# to share/cubreach/config (cmake/CubreachInstall.cmake, which leaves config/systemd out).
set(CUBREACH_SYSTEMD_UNIT_DIR "lib/systemd/system" CACHE STRING
    "Where `cmake --install` puts cubreachd.service (relative to the prefix unless absolute)")
install(CODE "
  set(CUBREACH_UNIT_TEMPLATE \"${PROJECT_SOURCE_DIR}/config/systemd/cubreachd.service\")
  set(CUBREACH_UNIT_OUT \"${CMAKE_CURRENT_BINARY_DIR}/cubreachd.service\")
  set(CUBREACH_BINDIR \"${CMAKE_INSTALL_BINDIR}\")
  set(CUBREACH_SYSCONFDIR \"${CMAKE_INSTALL_SYSCONFDIR}\")")
install(SCRIPT ${PROJECT_SOURCE_DIR}/cmake/ConfigureSystemdUnit.cmake)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/cubreachd.service
        DESTINATION ${CUBREACH_SYSTEMD_UNIT_DIR})

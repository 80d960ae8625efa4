# apps: the `cubreach` command line (verbs) and the `cubreachd` daemon.
add_library(cubreach_app_common STATIC common/daemon_config.cc)
target_include_directories(cubreach_app_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cubreach_app_common PUBLIC cubreach::core cubreach::rt cubreach::hal
                      cubreach::hal_fake PRIVATE cubreach_build_options)
# The module libraries, as they exist.
foreach(module kinematics drivers vision control sim)
  if(TARGET cubreach_${module})
    target_link_libraries(cubreach_app_common PUBLIC cubreach::${module})
  endif()
endforeach()

# Each module's verbs live in cubreach/<module>_verbs.cc (declared in cubreach/verbs.h).
add_executable(cubreach
  cubreach/main.cc
  cubreach/config_verbs.cc
  cubreach/demo_verb.cc
  cubreach/anfis_verbs.cc
  cubreach/vision_verbs.cc
  cubreach/sim_verbs.cc
  cubreach/ctl_verb.cc
  cubreach/can_verbs.cc)
target_link_libraries(cubreach PRIVATE cubreach_app_common cubreachd_core CLI11::CLI11
                      cubreach_build_options)

# The daemon's parts (control socket and protocol, systemd notification), also used by
# `cubreach ctl` and the tests.
add_library(cubreachd_core STATIC
  cubreachd/protocol.cc
  cubreachd/control_socket.cc
  cubreachd/systemd_notify.cc)
target_include_directories(cubreachd_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cubreachd_core PUBLIC cubreach::core nlohmann_json::nlohmann_json
                      PRIVATE PkgConfig::SYSTEMD cubreach_build_options)

add_executable(cubreachd cubreachd/main.cc)
target_link_libraries(cubreachd PRIVATE cubreachd_core cubreach_app_common CLI11::CLI11
                      cubreach_build_options)

install(TARGETS cubreach cubreachd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The simulator: scenarios, motor boards, the ODE world (DH agreement, limits, determinism,
# blow-ups), the renderer (ball centroid against the ground truth), the runner and the backend.
cubreach_add_test(sim_tests LABELS sim
  SOURCES scenario_test.cc motor_test.cc world_test.cc render_test.cc simulation_test.cc
          sim_lifecycle_test.cc
  DEPS cubreach::sim opencv_imgcodecs nlohmann_json::nlohmann_json)

# `cubreach sim` end to end (needs the whole command line built). REALTIME: the paced run's
# premise is a machine that gives the simulator the CPU (at normal priority beside four builds
# it kept to 0.6x of --rate 2).
if(TARGET cubreach)
  cubreach_add_test(sim_cli_tests REALTIME LABELS sim timing SOURCES cli_test.cc
                    DEPS opencv_imgcodecs)
  add_dependencies(sim_cli_tests cubreach)
endif()

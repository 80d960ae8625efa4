# sim: the ODE world with the iCub arm and head built from the DH tables, motor boards, scenarios,
# the EGL/OpenGL stereo renderer, the Simulation runner and the in-process `sim` HAL backend.
cubreach_add_library(sim
  SOURCES scenario.cc placement.cc environment.cc robot_model.cc ode_util.cc world.cc renderer.cc simulation.cc
          sim_robot.cc recorder.cc
  PUBLIC_DEPS cubreach::kinematics cubreach::hal cubreach::core cubreach::rt opencv_core
  PRIVATE_DEPS PkgConfig::ODE OpenGL::OpenGL OpenGL::EGL opencv_imgproc opencv_imgcodecs
               nlohmann_json::nlohmann_json)

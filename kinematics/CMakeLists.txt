# kinematics: the iCub's iKin DH chains, forward kinematics and Jacobians, board ↔ chain joint
# order, the root ↔ world transform, eye camera frames and pinhole projection. Used by the
# simulator and by control (gaze, triangulation, the oracle image Jacobian).
cubreach_add_library(kinematics
  SOURCES dh_chain.cc icub.cc frames.cc camera.cc body_volume.cc
  PUBLIC_DEPS cubreach::hal Eigen3::Eigen)

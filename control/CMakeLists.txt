# control: the controller's building blocks. One library, cubreach::control; each sub-module
# lists its sources in its own block below.

# --- anfis: the ANFIS network (model, RT inference with gradient, grid partition and
# subtractive clustering, hybrid training, RLS adaptation, model file, .fis I/O).
set(CUBREACH_CONTROL_ANFIS_SOURCES
  anfis/model.cc
  anfis/dataset.cc
  anfis/thread_pool.cc
  anfis/least_squares.cc
  anfis/structure.cc
  anfis/vector_kernels.cc
  anfis/training.cc
  anfis/rls.cc
  anfis/model_file.cc
  anfis/fis_io.cc)
set(CUBREACH_CONTROL_ANFIS_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json fmt::fmt)
# The hot loops (the clustering and Gram kernels, inference in the RT cycle, the training
# passes) are fully optimised and vectorised in every build: at -O2, inference is 2x slower.
set_source_files_properties(anfis/model.cc anfis/training.cc PROPERTIES COMPILE_OPTIONS "-O3")
# The kernels' clamps and selects vectorise only when comparisons are not treated as trapping
# (nothing here reads the floating-point exception flags).
set_source_files_properties(anfis/vector_kernels.cc PROPERTIES COMPILE_OPTIONS "-O3;-fno-trapping-math")

# --- learning (issue 7, learning half): motor babbling (Sobol' poses, the RT babbler), the
# babbling dataset file and coverage, the ANFIS forward model (bundle file, training, RT Predict,
# online RLS adaptation).
set(CUBREACH_CONTROL_LEARNING_SOURCES
  babbling/sobol.cc
  babbling/babbler.cc
  dataset.cc
  forward_model.cc
  forward_model/bundle.cc
  forward_model/training.cc)
set(CUBREACH_CONTROL_LEARNING_DEPS cubreach::hal cubreach::vision)

# --- reaching (issue 7, reaching half): gaze and triangulation, the image servo (with Broyden
# updates and the ball's pre-grasp target), the set-point limiter, the feature estimator, the
# real-time controller, and the oracle feature model from the exact kinematics.
set(CUBREACH_CONTROL_REACHING_SOURCES
  safety/setpoint_limiter.cc
  safety/fault_monitor.cc
  safety/group_output.cc
  safety/workspace_guard.cc
  gaze/stereo_rig.cc
  gaze/hand_pose.cc
  gaze/marker_calibration.cc
  gaze/eye_head_calibration.cc
  gaze/view_transfer.cc
  gaze/hand_gaze.cc
  gaze/gaze_controller.cc
  servo/image_servo.cc
  servo/broyden.cc
  servo/reach_target.cc
  servo/reach_prediction.cc
  estimator.cc
  controller.cc
  controller_cycle.cc
  oracle_model.cc)
set(CUBREACH_CONTROL_REACHING_DEPS cubreach::kinematics cubreach::vision cubreach::hal)

cubreach_add_library(control
  SOURCES ${CUBREACH_CONTROL_ANFIS_SOURCES} ${CUBREACH_CONTROL_LEARNING_SOURCES}
          ${CUBREACH_CONTROL_REACHING_SOURCES}
  PUBLIC_DEPS cubreach::core cubreach::rt Threads::Threads ${CUBREACH_CONTROL_ANFIS_DEPS}
              ${CUBREACH_CONTROL_LEARNING_DEPS} ${CUBREACH_CONTROL_REACHING_DEPS}
  PRIVATE_DEPS opencv_calib3d)  # eye-head calibration (solvePnP, calibrateHandEye)

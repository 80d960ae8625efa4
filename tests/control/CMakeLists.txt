# control tests (ctest -L control).

# --- learning (issue 7): babbling, the dataset file, the forward model (incl. the simulator run:
# ODE + EGL rendering + the vision pipeline, lock-step). The simulator run's size follows
# CUBREACH_LEARNING_SIM_POSES (default 1500; 300 under the sanitizers, see docs/forward-model.md).
cubreach_add_test(control_learning_tests LABELS control TIMEOUT 900
  SOURCES babbling_test.cc dataset_test.cc forward_model_test.cc
  DEPS cubreach::control cubreach::sim cubreach::hal_fake cubreach::vision cubreach::kinematics
       cubreach_test_allocation_counter)

# --- reaching (issue 7): the set-point limiter, stereo geometry and gaze, the image servo (with
# the oracle model), the estimator and the controller.
cubreach_add_test(control_reaching_tests LABELS control TIMEOUT 600
  SOURCES safety_test.cc workspace_guard_test.cc gaze_test.cc servo_test.cc estimator_test.cc
          controller_test.cc marker_calibration_test.cc
  DEPS cubreach::control cubreach::kinematics cubreach::sim cubreach::hal_fake cubreach_demo
       cubreach_test_allocation_counter)
# ...and on the simulator (tier 2, label slow): the gaze centres and triangulates the ball, the
# servo reaches fixed scenarios, the workspace guard keeps babbling off the table, and a hold into
# a table the guard does not know stops at the contact.
cubreach_add_test(control_reaching_sim_tests LABELS control slow TIMEOUT 600
  SOURCES reach_sim_test.cc arm_safety_sim_test.cc workspace_tiles_test.cc
  DEPS cubreach::control cubreach::kinematics cubreach::sim cubreach::hal_fake cubreach_demo)

# --- safety (issue 8): the daemon's fault monitor. Its own executable because it counts
# allocations (tests/support/allocation_counter.h). With it, the names of the enumerators that
# log lines and `status` use.
cubreach_add_test(control_safety_tests LABELS control
  SOURCES fault_monitor_test.cc enum_names_test.cc
  DEPS cubreach::control cubreach_test_allocation_counter)

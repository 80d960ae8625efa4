# bench/reach: reaching benchmarks (issue 7).

# --- learning (issue 7): held-out RMSE of the forward model against the number of babbling poses,
# babbled on the simulator, beside the same recipe trained on exact projections.
add_executable(reach_learning_curve learning_curve.cc)
target_link_libraries(reach_learning_curve PRIVATE cubreach_demo cubreach::control cubreach::sim cubreach::vision
                      cubreach_build_options)
set_target_properties(reach_learning_curve PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# --- reaching (issue 7): the table of reach_targets.sh (same balls; oracle, learnt, Broyden-only).
add_executable(reach_compare reach_compare.cc)
target_link_libraries(reach_compare PRIVATE nlohmann_json::nlohmann_json fmt::fmt
                      cubreach_build_options)
set_target_properties(reach_compare PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# --- the workspace guard (issue 18): a posture check and a babbling path check, beside the arm's
# forward kinematics.
add_executable(reach_workspace_guard_bench workspace_guard_bench.cc)
target_link_libraries(reach_workspace_guard_bench PRIVATE cubreach::control cubreach::kinematics
                      cubreach_build_options)
set_target_properties(reach_workspace_guard_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# --- the workspace tiles (issue 18): which part of the table the base box and the tiles reach.
add_executable(reach_workspace_coverage workspace_coverage.cc)
target_link_libraries(reach_workspace_coverage PRIVATE cubreach_demo cubreach_build_options)
set_target_properties(reach_workspace_coverage PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

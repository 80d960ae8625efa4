# control/anfis benchmarks: ours beside fuzzylite (inference) and beside the issue's goal
# (training), from the same run.
add_executable(anfis_inference_bench inference_bench.cc)
target_link_libraries(anfis_inference_bench PRIVATE cubreach::control PkgConfig::FUZZYLITE
                      cubreach_build_options)
target_link_libraries(anfis_inference_bench PRIVATE cubreach_build_paths)
set_target_properties(anfis_inference_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

add_executable(anfis_training_bench training_bench.cc)
target_link_libraries(anfis_training_bench PRIVATE cubreach::control cubreach_build_options)
set_target_properties(anfis_training_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

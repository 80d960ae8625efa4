# sim benchmarks: real-time factor with physics only and with 30 Hz stereo rendering, and
# milliseconds per rendered stereo pair, each printed beside the issue's goal.
add_executable(sim_bench sim_bench.cc)
target_link_libraries(sim_bench PRIVATE cubreach::sim CLI11::CLI11 cubreach_build_options)
set_target_properties(sim_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

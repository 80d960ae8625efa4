# cubreachd under load beside cyclictest (issue 8's benchmark): bench/daemon/run.sh runs it.
add_executable(daemon_bench daemon_bench.cc)
target_link_libraries(daemon_bench PRIVATE cubreach_bench_cyclictest cubreachd_core cubreach_app_common
                      nlohmann_json::nlohmann_json CLI11::CLI11 fmt::fmt cubreach_build_options)
target_compile_definitions(daemon_bench PRIVATE
  CUBREACH_DAEMON_BENCH_CONFIG="${CMAKE_CURRENT_SOURCE_DIR}/daemon_bench.yaml"
  CUBREACH_CUBREACHD="$<TARGET_FILE:cubreachd>")
set_target_properties(daemon_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
# Built with it, so that `--target daemon_bench` gives a cubreachd to run.
add_dependencies(daemon_bench cubreachd)

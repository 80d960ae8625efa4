# DDS benchmarks (issue 19): loop_latency.sh (cubreachd with and without DDS publishing beside
# cyclictest, through bench/daemon's daemon_bench) and netns.sh (our writers and readers across
# two network namespaces beside ddsperf). dds_bench is our side of both: dds::Participant and
# dds::Endpoint with the generated ROS types, as the daemon writes them. Not in ctest.
add_executable(dds_bench dds_bench.cc)
target_link_libraries(dds_bench PRIVATE cubreach::dds cubreach::ros2 CLI11::CLI11 fmt::fmt
                      cubreach_build_options)
set_target_properties(dds_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

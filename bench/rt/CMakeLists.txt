# cyclictest, the anchor of the latency benchmarks (rt_jitter here, daemon_bench in bench/daemon).
add_library(cubreach_bench_cyclictest STATIC cyclictest.cc)
target_include_directories(cubreach_bench_cyclictest PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cubreach_bench_cyclictest PUBLIC cubreach::rt PRIVATE fmt::fmt cubreach_build_options)

add_executable(rt_jitter rt_jitter.cc)
target_link_libraries(rt_jitter PRIVATE cubreach_bench_cyclictest cubreach::rt CLI11::CLI11 cubreach_build_options)
set_target_properties(rt_jitter PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# CAN benchmarks. can_codec_bench runs anywhere; can_vcan_bench needs vcan:
#   tests/vcan/run-in-uml.sh build/bench/can_vcan_bench
add_executable(can_codec_bench codec_bench.cc)
target_link_libraries(can_codec_bench PRIVATE cubreach::drivers cubreach_build_options)
set_target_properties(can_codec_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

add_executable(can_vcan_bench vcan_bench.cc)
target_link_libraries(can_vcan_bench PRIVATE cubreach::drivers cubreach::hal_fake CLI11::CLI11
                      cubreach_build_options)
target_link_libraries(can_vcan_bench PRIVATE cubreach_build_paths)
set_target_properties(can_vcan_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

add_executable(rt_jitter rt_jitter.cc)
target_link_libraries(rt_jitter PRIVATE cubreach::rt CLI11::CLI11 cubreach_build_options)
set_target_properties(rt_jitter PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

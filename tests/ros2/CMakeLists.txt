# ros2: messages, CDR, type hashes and MCAP files (docs/ros2.md).
cubreach_add_test(ros2_tests LABELS ros2
  SOURCES cdr_test.cc message_types_test.cc mcap_test.cc
  DEPS cubreach::ros2 yaml-cpp)

# The type hashes of ros2/message_types.cc against an independent Python reimplementation of
# rosidl's algorithm from the types' field lists.
add_executable(print_message_types print_message_types.cc)
target_link_libraries(print_message_types PRIVATE cubreach::ros2 cubreach_build_options)
set_target_properties(print_message_types PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME ros2.type_hashes
         COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/rihs01.py
                 --tool $<TARGET_FILE:print_message_types>)
set_tests_properties(ros2.type_hashes PROPERTIES LABELS ros2 TIMEOUT 60)

# The MCAP files and CDR bytes checked by tools we did not write: node's @mcap/core (CRCs,
# indexes, statistics) and @foxglove/rosmsg2-serialization (every message decoded with the
# schema in the file, and encoded again byte for byte); tests/ros2/node/.
add_executable(write_mcap_sample write_mcap_sample.cc)
target_link_libraries(write_mcap_sample PRIVATE cubreach::ros2 nlohmann_json::nlohmann_json
                      fmt::fmt cubreach_build_options)
set_target_properties(write_mcap_sample PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
add_test(NAME ros2.mcap_node_check
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/node_check.sh $<TARGET_FILE:write_mcap_sample>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(ros2.mcap_node_check PROPERTIES LABELS ros2 TIMEOUT 300)

# ros2: messages, CDR, type hashes and MCAP files (docs/ros2.md).
cubreach_add_test(ros2_tests LABELS ros2
  SOURCES cdr_test.cc message_types_test.cc mcap_test.cc
  DEPS cubreach::ros2)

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

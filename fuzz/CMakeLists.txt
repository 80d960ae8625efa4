# libFuzzer harnesses (preset `fuzz`, clang). scripts/run-fuzzers.sh builds them and runs each
# for a bounded time from its seed corpus in fuzz/corpus/<name>/.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzz harnesses need clang (use the `fuzz` preset)")
endif()
add_custom_target(fuzzers)

# cubreach_add_fuzzer(<name> SOURCES ... DEPS ...): builds fuzz/<name> (binary <name>_fuzz).
function(cubreach_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name}_fuzz ${ARG_SOURCES})
  target_link_libraries(${name}_fuzz PRIVATE ${ARG_DEPS} cubreach_build_options)
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name}_fuzz PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  add_dependencies(fuzzers ${name}_fuzz)
endfunction()

cubreach_add_fuzzer(config SOURCES config_fuzz.cc DEPS cubreach::core cubreach::rt cubreach::hal
                    cubreach_app_common)
foreach(harness anfis vision can control daemon ros2)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${harness}.cmake)
    include(${CMAKE_CURRENT_SOURCE_DIR}/${harness}.cmake)
  endif()
endforeach()

# Helpers that give every target of the project the same warnings, sanitizers and layout.

set(CUBREACH_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast
    -Wcast-align -Woverloaded-virtual -Wimplicit-fallthrough)
if(CUBREACH_WERROR)
  list(APPEND CUBREACH_WARNINGS -Werror)
endif()

add_library(cubreach_build_options INTERFACE)
target_compile_options(cubreach_build_options INTERFACE
  $<$<COMPILE_LANGUAGE:CXX>:${CUBREACH_WARNINGS}>)
if(CUBREACH_SANITIZE)
  target_compile_options(cubreach_build_options INTERFACE
    -fsanitize=${CUBREACH_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all
    # GCC's flow analysis under the sanitizers reports uninitialised members inside libstdc++
    # (std::regex's std::function states) that are not; the release build keeps the warning.
    $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
  target_link_options(cubreach_build_options INTERFACE -fsanitize=${CUBREACH_SANITIZE})
endif()
install(TARGETS cubreach_build_options EXPORT cubreachTargets)

# Where this build's sources and programs are (tests/support/build_paths.h), compiled from a
# file generated in the build tree: the tests' own sources carry no path, so they compile the
# same in every clone and the compiler cache hits. Built only where a test or benchmark links it.
file(GENERATE OUTPUT ${PROJECT_BINARY_DIR}/generated/build_paths.cc CONTENT
"#include \"tests/support/build_paths.h\"
namespace cubreach::build_paths {
const char kSourceDir[] = \"${PROJECT_SOURCE_DIR}\";
const char kCubreachExe[] = \"$<TARGET_FILE:cubreach>\";
const char kCubreachdExe[] = \"$<TARGET_FILE:cubreachd>\";
}  // namespace cubreach::build_paths
")
add_library(cubreach_build_paths STATIC EXCLUDE_FROM_ALL
            ${PROJECT_BINARY_DIR}/generated/build_paths.cc)
target_include_directories(cubreach_build_paths PUBLIC ${PROJECT_SOURCE_DIR})

# cubreach_add_library(<folder-name> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# Creates cubreach_<name> with alias cubreach::<name>; headers are included as
# "<folder>/<file>.h" from the source root.
function(cubreach_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(cubreach_${name} ${ARG_SOURCES})
  add_library(cubreach::${name} ALIAS cubreach_${name})
  set_target_properties(cubreach_${name} PROPERTIES EXPORT_NAME ${name}
                        OUTPUT_NAME cubreach_${name})
  target_include_directories(cubreach_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/cubreach>)
  target_link_libraries(cubreach_${name} PUBLIC ${ARG_PUBLIC_DEPS}
                        PRIVATE cubreach_build_options ${ARG_PRIVATE_DEPS})
  set_property(GLOBAL APPEND PROPERTY CUBREACH_LIBRARIES cubreach_${name})
endfunction()

# cubreach_add_test(<name> LABELS ... SOURCES ... DEPS ...)
# One GoogleTest executable, every test registered with ctest and labelled.
function(cubreach_add_test name)
  cmake_parse_arguments(ARG "REALTIME" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main
                        cubreach_build_paths cubreach_build_options)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  # REALTIME: the tests run at SCHED_RR where permitted (tests/support/run-realtime.sh), for
  # tests whose premise is a machine that gives them the CPU. gtest_discover_tests runs a
  # target's CROSSCOMPILING_EMULATOR in front of each test (and of the discovery).
  if(ARG_REALTIME)
    set_target_properties(${name} PROPERTIES
      CROSSCOMPILING_EMULATOR ${PROJECT_SOURCE_DIR}/tests/support/run-realtime.sh)
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR}
    PROPERTIES TIMEOUT ${ARG_TIMEOUT}
    DISCOVERY_TIMEOUT 60
    TEST_LIST ${name}_TESTS)
  # The labels are set by a script that ctest reads after the discovered tests: through
  # gtest_discover_tests' PROPERTIES a list of labels loses its separators (the second label
  # became a property's name).
  set(labels_script ${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake)
  file(WRITE ${labels_script}
    "if(${name}_TESTS)\n"
    "  set_tests_properties(\${${name}_TESTS} PROPERTIES LABELS \"${ARG_LABELS}\")\n"
    "endif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${labels_script})
endfunction()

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
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main
                        cubreach_build_options)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    CUBREACH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CUBREACH_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR}
    PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT}
    DISCOVERY_TIMEOUT 60)
endfunction()

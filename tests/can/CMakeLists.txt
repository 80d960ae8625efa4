# CAN tests (ctest label `can`). The pure ones are ordinary GoogleTest executables; those that
# need vcan run through tests/vcan/run-in-uml.sh, one ctest entry per executable (booting the
# user-mode kernel costs seconds, so not once per test case).
cubreach_add_test(can_unit_tests LABELS can
  SOURCES codec_test.cc socketcan_pure_test.cc bus_config_test.cc virtual_board_test.cc
  DEPS cubreach::drivers
  TIMEOUT 120)

# A gtest filter that matches nothing runs no test and exits 0: each entry below that selects
# tests by filter fails instead when its output says that no test ran.
set(CUBREACH_NO_TEST_RAN "\\[==========\\] 0 tests from")

# cubreach_add_vcan_test(<name> SOURCES ... DEPS ... [FILTER <gtest filter>]
#                        [HOST_ONLY_FILTER <gtest filter>] [TIMEOUT s])
# One executable, one ctest entry run through run-in-uml.sh (FILTER selects what needs vcan).
# AddressSanitizer cannot run inside user-mode Linux (its fixed shadow mapping, up to
# 0x10007fff8000, does not fit in UML's 512 GiB user address space), so in an ASan build the
# entry runs, on a host without vcan, only HOST_ONLY_FILTER on the host; without one it is not
# registered (its logic is covered by the executable's Memory/* variants, see below).
set(CUBREACH_VCAN_RUNNER ${PROJECT_SOURCE_DIR}/tests/vcan/run-in-uml.sh)
function(cubreach_add_vcan_test name)
  cmake_parse_arguments(ARG "" "FILTER;HOST_ONLY_FILTER;TIMEOUT;IFACES" "SOURCES;DEPS" ${ARGN})
  if(NOT ARG_FILTER)
    set(ARG_FILTER "*")
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 90)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main
                        cubreach_build_paths cubreach_build_options)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  set(host_only "")
  if(CUBREACH_SANITIZE MATCHES "address")
    if(NOT ARG_HOST_ONLY_FILTER)
      message(STATUS "${name}: not registered in this AddressSanitizer build (ASan cannot run "
                     "inside user-mode Linux)")
      return()
    endif()
    set(host_only --host-only-args "--gtest_filter=${ARG_HOST_ONLY_FILTER}")
  endif()
  set(ifaces "")
  if(ARG_IFACES)  # the runner's default: vcan0 vcan1
    set(ifaces --ifaces "${ARG_IFACES}")
  endif()
  add_test(NAME ${name}
           COMMAND ${CUBREACH_VCAN_RUNNER} --timeout ${ARG_TIMEOUT} ${host_only} ${ifaces} --
                   $<TARGET_FILE:${name}> --gtest_color=no --gtest_filter=${ARG_FILTER})
  math(EXPR ctest_timeout "${ARG_TIMEOUT} + 15")
  # Alone: the guest has one CPU, and beside another heavy test (ctest -j2) it stalls for
  # 100 ms and more, so that boards look silent and replies come late.
  set_tests_properties(${name} PROPERTIES LABELS "can;vcan" TIMEOUT ${ctest_timeout}
                       RUN_SERIAL TRUE WORKING_DIRECTORY ${PROJECT_BINARY_DIR}
                       FAIL_REGULAR_EXPRESSION "${CUBREACH_NO_TEST_RAN}")
endfunction()

cubreach_add_vcan_test(can_socket_vcan_tests
  SOURCES raw_socket_vcan_test.cc
  DEPS cubreach::drivers
  HOST_ONLY_FILTER "SocketErrors.*")

cubreach_add_vcan_test(can_boards_tests
  SOURCES boards_test.cc
  DEPS cubreach::drivers cubreach::hal_fake
  FILTER "Vcan*"
  TIMEOUT 150)
# The same tests on the in-process MemoryBus, on the host (and under ASan): one entry, as the
# Rig of each test runs for a second or so. Its boards are threads that emulate the firmware's
# 1 ms tick: at SCHED_RR where permitted (tests/support/run-realtime.sh), as in the guest, so that
# a busy host does not make their rhythm slip (the CAN-vs-direct RMS went from 0.0005 to 0.028
# rad beside two busy loops at normal priority), and alone (RUN_SERIAL): beside the simulator's
# learning test (ODE and llvmpipe) it reached 0.015-0.026 rad even at SCHED_RR.
add_test(NAME can_boards_memory_tests
         COMMAND ${PROJECT_SOURCE_DIR}/tests/support/run-realtime.sh
                 $<TARGET_FILE:can_boards_tests> --gtest_color=no --gtest_filter=Memory/*)
set_tests_properties(can_boards_memory_tests PROPERTIES LABELS "can;timing" TIMEOUT 120 RUN_SERIAL TRUE
                     WORKING_DIRECTORY ${PROJECT_BINARY_DIR}
                     FAIL_REGULAR_EXPRESSION "${CUBREACH_NO_TEST_RAN}")

# The boards in front of the ODE simulation (sim/), when it is built.
if(TARGET cubreach_sim)
  cubreach_add_vcan_test(can_sim_tests
    SOURCES sim_test.cc
    DEPS cubreach::drivers cubreach::hal_fake cubreach::sim
    FILTER "Vcan*"
    TIMEOUT 120)
  add_test(NAME can_sim_memory_tests COMMAND can_sim_tests --gtest_color=no --gtest_filter=Memory/*)
  # Real-time board ticks against a lock-step reference: alone, so that a loaded machine does
  # not slow the boards' clock behind the wall clock the test samples with. (It once hung for
  # 30 minutes: the two ODE worlds shared ODE's process-wide step threading, fixed in sim/world.)
  set_tests_properties(can_sim_memory_tests PROPERTIES LABELS "can;timing" TIMEOUT 120 RUN_SERIAL TRUE
                       WORKING_DIRECTORY ${PROJECT_BINARY_DIR}
                       FAIL_REGULAR_EXPRESSION "${CUBREACH_NO_TEST_RAN}")
endif()

# The command line, end to end (needs the cubreach executable).
if(TARGET cubreach)
  set(cli_host_only "")
  if(CUBREACH_SANITIZE MATCHES "address")
    set(cli_host_only --host-only-args --host-only)
  endif()
  add_test(NAME can_cli_tests
           COMMAND ${CUBREACH_VCAN_RUNNER} --timeout 150 ${cli_host_only} --
                   ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:cubreach>
                   ${PROJECT_SOURCE_DIR})
  set_tests_properties(can_cli_tests PROPERTIES LABELS "can;vcan" TIMEOUT 165
                       WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
endif()

#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test:
#   1. the release build and all its tests (every module; the CAN ones inside a user-mode Linux
#      kernel when this host has no vcan),
#   2. the ASan+UBSan build of the modules that take outside input (config, the real-time
#      parts, the daemon protocol, the CAN codec and boards, vision, ANFIS, the cameras) and
#      their tests (the simulator, control and CLI tests run in step 1 only: under the
#      sanitizers they would not fit CI's time on two cores),
#   3. every libFuzzer harness for a bounded time (FUZZ_SECONDS each, default 20).
# Exits non-zero at the first failure.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)

step() { printf '\n=== %s (%s)\n' "$*" "$(date +%T)"; }

step "dependencies"
scripts/install-deps.sh

step "release build"
cmake --preset release >/dev/null
cmake --build --preset release -j "$jobs"
step "release tests"
ctest --preset release -j "$jobs"

asan_targets=(core_tests rt_tests hal_tests daemon_tests kinematics_tests
  can_unit_tests can_boards_tests
  anfis_model_test anfis_structure_test anfis_training_test anfis_io_test anfis_rls_test
  anfis_rt_test anfis_fuzzylite_test
  vision_ellipse_tests vision_color_tests vision_pipeline_tests vision_detection_tests
  vision_stereo_tests vision_realtime_tests shm_camera_tests cv_camera_tests)
# Labels of those tests; the vcan ones (user-mode Linux) and the command-line ones need targets
# that are not built here.
asan_labels='^(core|rt|hal|daemon|kinematics|can|anfis|vision|camera)$'
asan_exclude='^(can_sim|can_cli|can_.*vcan|apps\.)'

step "ASan+UBSan build"
cmake --preset asan >/dev/null
cmake --build --preset asan -j "$jobs" --target "${asan_targets[@]}"
step "ASan+UBSan tests"
ctest --preset asan -j "$jobs" -L "$asan_labels" -LE vcan -E "$asan_exclude" --no-tests=error

step "fuzzing"
scripts/run-fuzzers.sh "${FUZZ_SECONDS:-20}"

step "all tests passed"

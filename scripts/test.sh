#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test:
#   1. the release build and all its tests (every module; the CAN ones inside a user-mode Linux
#      kernel when this host has no vcan),
#   2. the ASan+UBSan build and its tests,
#   3. every libFuzzer harness for a bounded time (FUZZ_SECONDS each, default 30).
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

step "ASan+UBSan build"
cmake --preset asan >/dev/null
cmake --build --preset asan -j "$jobs"
step "ASan+UBSan tests"
ctest --preset asan -j "$jobs"

step "fuzzing"
scripts/run-fuzzers.sh "${FUZZ_SECONDS:-30}"

step "all tests passed"

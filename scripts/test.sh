#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test, in tiers ordered so that a failure
# shows early:
#   1. unit: the release build and its tests that need neither the simulator's long runs nor
#      user-mode Linux (minutes),
#   2. simulator: the release tests labelled `slow` (the simulator, the daemon's and the
#      demo's end-to-end runs, learning and reaching),
#   3. uml: the release tests labelled `vcan`, run inside a user-mode Linux kernel when this
#      host has no vcan (one at a time: the guest has one CPU),
#   4. sanitizers: the ASan+UBSan build of the modules that take outside input (config, the
#      real-time parts, the daemon protocol, the CAN codec and boards, vision, ANFIS, the
#      cameras) and their tests (the simulator, control and CLI tests run in tiers 1-3 only:
#      under the sanitizers they would not fit CI's time on two cores),
#   5. fuzzing: every libFuzzer harness for a bounded time (FUZZ_SECONDS each, default 20)
#      with a fixed seed (FUZZ_SEED, default 1), so that the verdict repeats.
# Exits non-zero at the first failure. Whatever the outcome it ends with a table of the steps'
# seconds, the slowest ten tests and the compiler cache's hit rate. When every tier passed on a
# clean work tree, the commit is written to ${XDG_STATE_HOME:-~/.local/state}/cubreach/ci-passed.
#
#   scripts/test.sh           every tier (what .ci/run runs)
#   scripts/test.sh --quick   the unit tier only, for quick checks while working
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
case "${1:-}" in
  --quick) quick=1 ;;
  "") ;;
  *) echo "usage: scripts/test.sh [--quick]" >&2; exit 2 ;;
esac
jobs=$(nproc)
log_dir=build/test-logs
mkdir -p "$log_dir"
: > "$log_dir/tests.tsv"  # tree, seconds, test: every test run by ctest below

step_names=()
step_seconds=()
step_started=0
step_name=""
end_step() {
  if [[ -n "$step_name" ]]; then
    step_names+=("$step_name")
    step_seconds+=($(($(date +%s) - step_started)))
    step_name=""
  fi
}
step() {
  end_step
  step_name="$*"
  step_started=$(date +%s)
  printf '\n=== %s (%s)\n' "$*" "$(date +%T)"
}

# The compiler cache's counters before the builds, to report this run's hits alone.
ccache_counts() {
  command -v ccache >/dev/null || { echo "0 0"; return; }
  ccache --print-stats 2>/dev/null | awk '
    /^(direct|preprocessed)_cache_hit\t/ { hit += $2 }
    /^cache_miss\t/ { miss += $2 }
    END { print hit + 0, miss + 0 }'
}
read -r ccache_hits0 ccache_misses0 < <(ccache_counts)

# ctest in one tier; every test's seconds go to tests.tsv for the slowest-ten table.
run_ctest() {
  local tree=$1
  shift
  local out="$log_dir/ctest-$tree-$(date +%s%N).log"
  local status
  set +e
  ctest "$@" 2>&1 | tee "$out"
  status=${PIPESTATUS[0]}
  set -e
  awk -v tree="$tree" '
    match($0, /Test +#[0-9]+: [^ ]+/) {
      name = substr($0, RSTART, RLENGTH); sub(/Test +#[0-9]+: /, "", name)
      if (match($0, /[0-9.]+ sec/)) print tree "\t" substr($0, RSTART, RLENGTH - 4) "\t" name
    }' "$out" >> "$log_dir/tests.tsv"
  return "$status"
}

summary() {
  local status=$?
  # Reporting only: nothing here may change the exit status (a pipe closed early is SIGPIPE).
  set +e +o pipefail
  end_step
  local total=0 i
  printf '\n=== summary: %s\n' "$([[ $status -eq 0 ]] && echo passed || echo "FAILED (exit $status)")"
  printf '%-34s %8s\n' step seconds
  for i in "${!step_names[@]}"; do
    printf '%-34s %8d\n' "${step_names[$i]}" "${step_seconds[$i]}"
    total=$((total + step_seconds[i]))
  done
  printf '%-34s %8d\n' total "$total"
  if [[ -s "$log_dir/tests.tsv" ]]; then
    printf '\nslowest tests (tree, seconds, test):\n'
    sort -t$'\t' -k2,2 -g -r "$log_dir/tests.tsv" |
      awk -F'\t' 'NR <= 10 { printf "  %-8s %8.2f  %s\n", $1, $2, $3 }'
  fi
  local hits misses
  read -r hits misses < <(ccache_counts)
  hits=$((hits - ccache_hits0))
  misses=$((misses - ccache_misses0))
  if ((hits + misses > 0)); then
    printf '\ncompiler cache: %d hits, %d misses (%d%% hit rate)\n' "$hits" "$misses" \
      $((100 * hits / (hits + misses)))
  elif ! command -v ccache >/dev/null; then
    printf '\ncompiler cache: ccache not installed, built without it\n'
  else
    printf '\ncompiler cache: nothing compiled\n'
  fi
  exit "$status"
}
trap summary EXIT

# Records the commit that passed every tier, for whoever hands work over next.
record_pass() {
  local state="${XDG_STATE_HOME:-$HOME/.local/state}/cubreach"
  local commit
  commit=$(git rev-parse HEAD 2>/dev/null) || { echo "not a git checkout: no pass recorded"; return; }
  if [[ -n "$(git status --porcelain --untracked-files=no 2>/dev/null)" ]]; then
    echo "the work tree differs from $commit: no pass recorded in $state/ci-passed"
    return
  fi
  mkdir -p "$state"
  printf '%s\n' "$commit" > "$state/ci-passed.tmp"
  mv -f "$state/ci-passed.tmp" "$state/ci-passed"
  echo "recorded $commit in $state/ci-passed"
}

step "dependencies"
scripts/install-deps.sh

step "release build"
cmake --preset release >/dev/null
cmake --build --preset release -j "$jobs"

step "tier 1: unit tests"
run_ctest release --preset release -j "$jobs" -LE '^(slow|vcan)$' --no-tests=error
if ((quick)); then
  echo "--quick: the unit tier passed; the simulator, uml, sanitizer and fuzzing tiers did not run"
  exit 0
fi

step "tier 2: simulator tests"
run_ctest release --preset release -j "$jobs" -L '^slow$' -LE '^vcan$' --no-tests=error

step "tier 3: user-mode Linux (vcan) tests"
run_ctest release --preset release -L '^vcan$' --no-tests=error

asan_targets=(core_tests rt_tests hal_tests daemon_tests kinematics_tests
  vision_worker_tests daemon_can_lifecycle_tests
  can_unit_tests can_boards_tests
  anfis_model_test anfis_structure_test anfis_training_test anfis_io_test anfis_rls_test
  anfis_rt_test anfis_fuzzylite_test
  vision_ellipse_tests vision_color_tests vision_pipeline_tests vision_detection_tests
  vision_stereo_tests vision_realtime_tests shm_camera_tests cv_camera_tests
  cv_camera_calibration_tests ros2_tests print_message_types write_mcap_sample)
# Labels of those tests; the vcan ones (user-mode Linux) and the command-line ones need targets
# that are not built here.
asan_labels='^(core|rt|hal|daemon|kinematics|can|anfis|vision|camera|ros2)$'
asan_exclude='^(can_sim|can_cli|can_.*vcan|apps\.)'

step "tier 4: ASan+UBSan build"
cmake --preset asan >/dev/null
cmake --build --preset asan -j "$jobs" --target "${asan_targets[@]}"
step "tier 4: ASan+UBSan tests"
run_ctest asan --preset asan -j "$jobs" -L "$asan_labels" -LE '^vcan$' -E "$asan_exclude" \
  --no-tests=error

step "tier 5: fuzz build"
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz --target fuzzers -j "$jobs"
step "tier 5: fuzzing"
FUZZ_SEED=${FUZZ_SEED:-1} scripts/run-fuzzers.sh "${FUZZ_SECONDS:-20}"

end_step
record_pass

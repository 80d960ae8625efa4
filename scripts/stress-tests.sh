#!/usr/bin/env bash
# Runs the timing-sensitive tests (ctest label `timing`) and the user-mode Linux ones (`vcan`)
# N times with two CPU-burning processes beside them (as a machine busy with another build
# would be), and reports every failure: the suite's own check that no test fails because the
# machine is busy.
#
#   scripts/stress-tests.sh [N]     N rounds (default 10) on the release build
#   STRESS_LABELS='^timing$' scripts/stress-tests.sh 3     another selection of labels
#
# Exits 0 when every test passed in every round; the table lists each test's failures.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-10}
labels=${STRESS_LABELS:-'^(timing|vcan)$'}
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || { echo "usage: scripts/stress-tests.sh [N]" >&2; exit 2; }

if [[ ! -f build/CMakeCache.txt ]]; then
  scripts/install-deps.sh
  cmake --preset release >/dev/null
fi
cmake --build --preset release -j "$(nproc)" >/dev/null

burners=()
stop_burners() {
  ((${#burners[@]} == 0)) || kill "${burners[@]}" 2>/dev/null || true
  wait 2>/dev/null || true
}
trap stop_burners EXIT
for _ in 1 2; do
  bash -c 'while :; do :; done' &
  burners+=($!)
done
echo "stress: two busy loops (pids ${burners[*]}); $rounds rounds of ctest -L '$labels'"

log_dir=build/test-logs/stress
rm -rf "$log_dir"
mkdir -p "$log_dir"
declare -A runs failures
for ((round = 1; round <= rounds; round++)); do
  start=$(date +%s)
  ctest --preset release -L "$labels" --no-tests=error -j 1 > "$log_dir/round-$round.log" 2>&1 || true
  while IFS= read -r line; do
    name=$(sed -E 's/.*Test +#[0-9]+: ([^ ]+).*/\1/' <<< "$line")
    runs[$name]=$((${runs[$name]:-0} + 1))
    if ! grep -q ' Passed ' <<< "$line"; then
      failures[$name]=$((${failures[$name]:-0} + 1))
    fi
  done < <(grep -E 'Test +#[0-9]+: ' "$log_dir/round-$round.log")
  # A result line without " Passed " (a name such as ...ATimeoutAndComesLater must not count).
  failed=$(grep -E 'Test +#[0-9]+: ' "$log_dir/round-$round.log" | grep -vc ' Passed ' || true)
  echo "stress: round $round/$rounds: $failed failed ($(($(date +%s) - start)) s)"
done

total_failures=0
printf '\n%-72s %5s %8s\n' test runs failures
for name in $(printf '%s\n' "${!runs[@]}" | sort); do
  printf '%-72s %5d %8d\n' "$name" "${runs[$name]}" "${failures[$name]:-0}"
  total_failures=$((total_failures + ${failures[$name]:-0}))
done
echo "stress: $total_failures failures in $rounds rounds (logs in $log_dir)"
((total_failures == 0))

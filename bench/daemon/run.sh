#!/usr/bin/env bash
# bench/daemon/run.sh [daemon_bench options, e.g. --duration 60]: issue 8's daemon benchmark.
# Runs build/bench/daemon_bench (cmake --build --preset release --target daemon_bench) into a
# new run folder (OUT=..., default /tmp/cubreach-daemon-bench-UTCTIME) and keeps its report
# there as report.txt, beside cubreachd's log and the recording it measured.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${DAEMON_BENCH:-$root/build/bench/daemon_bench}
if [[ ! -x $bin ]]; then
  echo "run.sh: no $bin; build it: cmake --preset release && cmake --build --preset release --target daemon_bench" >&2
  exit 2
fi
out=${OUT:-/tmp/cubreach-daemon-bench-$(date -u +%Y%m%d-%H%M%S)}
mkdir -p "$out"
# The vision thread's colour database (daemon_bench.yaml: colors.yaml in the run folder).
if [[ ! -s $out/colors.yaml ]]; then
  "$root/build/bin/cubreach" demo --colours-only --out "$out" > "$out/colours.log" 2>&1
fi
"$bin" --out "$out" "$@" 2>&1 | tee "$out/report.txt"
exit "${PIPESTATUS[0]}"

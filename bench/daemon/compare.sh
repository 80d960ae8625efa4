#!/usr/bin/env bash
# bench/daemon/compare.sh OTHER_CUBREACHD [daemon_bench options, e.g. --duration 120]: the daemon
# benchmark for two cubreachd builds in one run — OTHER_CUBREACHD (e.g. a copy of the binary
# before a change) and this tree's build/bin/cubreachd — alternated A B A B, so that both see
# the same minutes of this shared machine's load. Each run keeps its folder under OUT (default
# /tmp/cubreach-daemon-compare-UTCTIME); the end prints each run's latency rows beside
# cyclictest's (measured in the same seconds as that run) and its cycle work.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
if [[ $# -lt 1 || ! -x $1 ]]; then
  echo "usage: $0 OTHER_CUBREACHD [daemon_bench options]" >&2
  exit 2
fi
other=$(realpath "$1")
shift
this=$root/build/bin/cubreachd
out=${OUT:-/tmp/cubreach-daemon-compare-$(date -u +%Y%m%d-%H%M%S)}
rounds=${ROUNDS:-2}
mkdir -p "$out"
# One colour database for every run (run.sh learns it into a run folder that has none).
"$root/build/bin/cubreach" demo --colours-only --out "$out/colours" > "$out/colours.log" 2>&1
for ((round = 1; round <= rounds; ++round)); do
  for which in other this; do
    bin=$other
    [[ $which == this ]] && bin=$this
    run=$out/$round-$which
    mkdir -p "$run"
    cp "$out/colours/colors.yaml" "$run/colors.yaml"
    echo "== round $round: $which ($bin)"
    OUT=$run "$root/bench/daemon/run.sh" --cubreachd "$bin" "$@" > "$run/stdout.txt" 2>&1 ||
      { echo "compare.sh: the run failed, see $run/stdout.txt" >&2; exit 1; }
  done
done
echo
echo "other = $other"
echo "this  = $this"
for run in "$out"/*-other "$out"/*-this; do
  echo "--- $(basename "$run")"
  grep -E "^(wake-up latency|cubreachd loop|cyclictest |ratio cubreachd|cubreachd compute_us)" \
    "$run/report.txt"
done

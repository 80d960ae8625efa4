#!/usr/bin/env bash
# bench/reach/reach_targets.sh: issue 7's reach benchmark. Reaches the same N ball positions
# (the demo's ball, then N-1 random reachable ones on the table, from the demo's seed) three
# times on the simulator, with vision in the loop:
#   oracle   the servo with the exact Jacobian of the simulator's kinematics (the anchor),
#   learnt   the servo with the learnt forward model's Jacobian,
#   broyden  the servo with a Broyden-only Jacobian (probed at the start, rank-one updates),
# and prints the comparison (build/bench/reach_compare).
#
#   bench/reach/reach_targets.sh [--model MODEL.json] [--targets N] [--out DIR]
#
# Without --model, a full `cubreach demo` first babbles and trains one (its run is kept in
# DIR/train). Run from the source tree after building (cmake --preset release && ninja -C build).
set -euo pipefail
model="" targets=100 out=build/bench-reach
while [[ $# -gt 0 ]]; do
  case "$1" in
    --model) model="$2"; shift 2 ;;
    --targets) targets="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "usage: $0 [--model MODEL.json] [--targets N] [--out DIR]" >&2; exit 2 ;;
  esac
done
cubreach=build/bin/cubreach compare=build/bench/reach_compare
for program in "$cubreach" "$compare"; do
  [[ -x "$program" ]] || { echo "$0: $program is not built" >&2; exit 2; }
done
mkdir -p "$out"
if [[ -z "$model" ]]; then
  "$cubreach" demo --out "$out/train" > "$out/train.log" 2>&1 || true
  model="$out/train/model.json"
  [[ -f "$model" ]] || { echo "$0: training failed, see $out/train.log" >&2; exit 1; }
fi
# A failed reach makes the demo exit 1; the comparison says which.
run() {
  local label=$1; shift
  echo "[$(date +%T)] $label: cubreach demo $* --targets $targets" >&2
  local start=$SECONDS
  "$cubreach" demo "$@" --targets "$targets" --out "$out/$label" > "$out/$label.log" 2>&1 || true
  [[ -f "$out/$label/summary.json" ]] || { echo "$0: $label wrote no summary, see $out/$label.log" >&2; exit 1; }
  echo "[$(date +%T)] $label: done in $((SECONDS - start)) s wall" >&2
}
run oracle --oracle
run learnt --model "$model"
run broyden --model "$model" --jacobian broyden
"$compare" oracle="$out/oracle/summary.json" learnt="$out/learnt/summary.json" \
  broyden="$out/broyden/summary.json" | tee "$out/comparison.txt"

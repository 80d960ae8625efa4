#!/usr/bin/env bash
# bench/reach/reach_targets.sh: issue 7's reach benchmark. Reaches the same N ball positions
# (the demo's ball, then N-1 random reachable ones on the table, from each seed) on the
# simulator, with vision in the loop, once per Jacobian:
#   oracle   the servo with the exact Jacobian of the simulator's kinematics (the anchor),
#   learnt   the servo with the learnt forward model's Jacobian,
#   broyden  the servo with a Broyden-only Jacobian (probed at the start, rank-one updates),
# and prints the comparison (build/bench/reach_compare) per seed, then each run's success
# over the seeds and its mean. The seeds are fixed before the run (issue 18: a figure is the
# mean over at least three seeds, each reported, none chosen after looking at its result).
#
#   bench/reach/reach_targets.sh [--model MODEL.json|RUN_DIR] [--targets N] [--seeds 1,7,13]
#                                [--jacobians oracle,learnt,broyden] [--out DIR]
#
# Without --model, a full `cubreach demo` first babbles and trains one (its run is kept in
# DIR/train). --model MODEL.json benchmarks the first tile's box; --model RUN_DIR (a full demo's
# folder) every workspace tile (apps/common/workspace_tiles.h). Run from the source tree after building (cmake --preset release && ninja -C build).
set -euo pipefail
model="" targets=100 out=build/bench-reach seeds=1,7,13 jacobians=oracle,learnt,broyden
usage="usage: $0 [--model MODEL.json] [--targets N] [--seeds S1,S2,...] [--jacobians oracle,learnt,broyden] [--out DIR]"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --model) model="$2"; shift 2 ;;
    --targets) targets="$2"; shift 2 ;;
    --seeds) seeds="$2"; shift 2 ;;
    --jacobians) jacobians="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "$usage" >&2; exit 2 ;;
  esac
done
IFS=, read -r -a seed_list <<< "$seeds"
IFS=, read -r -a jacobian_list <<< "$jacobians"
[[ ${jacobian_list[0]} == oracle ]] || { echo "$0: the first Jacobian is the anchor: oracle" >&2; exit 2; }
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
# A model file is one box's (the first workspace tile's): the oracle works in that box too. A run
# folder holds every tile's model: the balls come from the whole tiled workspace, and the oracle
# works in every tile.
oracle_tiles=(--tiles 1)
[[ -d "$model" ]] && oracle_tiles=()
# A failed reach makes the demo exit 1; the comparison says which.
run() {
  local label=$1; shift
  echo "[$(date +%T)] $label: cubreach demo $* --targets $targets" >&2
  local start=$SECONDS
  "$cubreach" demo "$@" --targets "$targets" --out "$out/$label" > "$out/$label.log" 2>&1 || true
  [[ -f "$out/$label/summary.json" ]] || { echo "$0: $label wrote no summary, see $out/$label.log" >&2; exit 1; }
  echo "[$(date +%T)] $label: done in $((SECONDS - start)) s wall" >&2
}
for seed in "${seed_list[@]}"; do
  summaries=()
  for jacobian in "${jacobian_list[@]}"; do
    case "$jacobian" in
      oracle) run "seed$seed-oracle" --oracle "${oracle_tiles[@]}" --seed "$seed" ;;
      learnt) run "seed$seed-learnt" --model "$model" --seed "$seed" ;;
      broyden) run "seed$seed-broyden" --model "$model" --jacobian broyden --seed "$seed" ;;
      *) echo "$usage" >&2; exit 2 ;;
    esac
    summaries+=("$jacobian=$out/seed$seed-$jacobian/summary.json")
  done
  echo "seed $seed:"
  "$compare" "${summaries[@]}"
done | tee "$out/comparison.txt"
# Success per run and seed, and the mean over the seeds (from the summaries' own counts).
{
  echo
  echo "success over seeds ${seeds} (${targets} balls each):"
  for jacobian in "${jacobian_list[@]}"; do
    line=$(printf '  %-8s' "$jacobian") total=0
    for seed in "${seed_list[@]}"; do
      n=$(grep -o '"succeeded": [0-9]*' "$out/seed$seed-$jacobian/summary.json" | head -1 | cut -d' ' -f2)
      refused=$(grep -c '"refused"' "$out/seed$seed-$jacobian/summary.json" || true)
      line+=$(printf '  seed %s: %3d (%d refused)' "$seed" "$n" "$refused")
      total=$((total + n))
    done
    echo "$line  mean: $(awk -v t="$total" -v k="${#seed_list[@]}" 'BEGIN { printf "%.1f", t / k }')"
  done
} | tee -a "$out/comparison.txt"

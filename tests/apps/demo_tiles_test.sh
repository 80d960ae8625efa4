#!/usr/bin/env bash
# `cubreach demo` over two workspace tiles (apps/common/workspace_tiles.h), learnt on the
# simulator: the base box and the tile beside it. The ball lies 10 cm left of the scenario's,
# where the base box knows no posture (demo_quick_test: refused there, by the exact kinematics
# too) and the second tile's box does. The run must learn both tiles, give the ball to the
# second, and reach it (exit 0, all_succeeded, the summary naming the tile); a rerun on the
# learnt folder (--model RUN_DIR) reaches it again without babbling, and with the first tile
# only (--tiles 1) refuses it before the arm moves.
set -uo pipefail
cubreach=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "demo_tiles_test: $*" >&2; exit 1; }

printf 'name: ball-beside-the-box\nball: {colour: red, radius: 0.04, position: [0.25, 0.0, 0.59]}\n' \
  > "$tmp/ball.yaml"
# 500 poses a tile with the quick recipe (held-out ~0.7 px), as the full demo's later tiles.
cat > "$tmp/demo.yaml" <<YAML
scenario: $tmp/ball.yaml
targets: 1
arms: [right]   # the right arm's tiles; demo_left_arm_test.sh covers the left arm
full: {babble_poses: 500, training: {radius: 0.85, epochs: 40}}
tile_sizes: {babble_poses: 500, training: {radius: 0.85, epochs: 40}}
tile_shifts_deg:
  - [0, 0, 0, 0, 0, 0]
  - [-13, -18, 11, -8, -4, 14]
YAML

# A tile whose box leaves the joint limits: an error at the file, line and key, before anything
# runs (exit 2).
printf 'tile_shifts_deg:\n  - [0, 0, 0, 0, 0, 0]\n  - [0, 0, 0, 30, 0, 0]\n' > "$tmp/bad.yaml"
"$cubreach" demo --config "$tmp/bad.yaml" --out "$tmp/bad" > /dev/null 2> "$tmp/bad.log"
status=$?
[[ $status -eq 2 ]] || fail "a tile outside the limits: exit $status, not 2"
grep -q "bad.yaml:3.*tile_shifts_deg\[1\].*joint 3" "$tmp/bad.log" ||
  fail "a tile outside the limits: the error does not name file, line and key: $(cat "$tmp/bad.log")"

start=$SECONDS
"$cubreach" demo --config "$tmp/demo.yaml" --json --out "$tmp/run" > "$tmp/run.json" 2> "$tmp/run.log"
status=$?
wall=$((SECONDS - start))
[[ $status -eq 0 ]] || fail "exit status $status (0 = the reach succeeded): $(grep -E 'reach|training.*done' "$tmp/run.log")"
grep -q '"all_succeeded": true' "$tmp/run.json" || fail "exit 0 but the reach did not succeed"
for f in model.json babble.dat tiles/tile-1/model.json tiles/tile-1/babble.dat; do
  [[ -s "$tmp/run/$f" ]] || fail "no $f in the run folder"
done
grep -q '"tile": "tile-1"' "$tmp/run.json" || fail "the ball was not given to tile-1: $(grep 'reach 1' "$tmp/run.log")"
grep -q "reach 1/1 with .*tile-1.*: reached" "$tmp/run.log" || fail "no reach line naming tile-1: $(grep 'reach 1' "$tmp/run.log")"
grep -q "## Workspace tiles" "$tmp/run/report.md" || fail "the report has no tiles table"
echo "demo_tiles_test: learnt 2 tiles and reached the ball with tile-1 in ${wall} s: $(grep 'reach 1/1' "$tmp/run.log" | sed 's/.*— //')"

# The learnt folder again: every tile's model loaded, nothing babbled, the ball reached.
"$cubreach" demo --config "$tmp/demo.yaml" --model "$tmp/run" --json --out "$tmp/again" \
  > "$tmp/again.json" 2> "$tmp/again.log" || fail "--model RUN_DIR: exit $?: $(grep 'reach 1' "$tmp/again.log")"
grep -q "model: loaded $tmp/run/tiles/tile-1/model.json" "$tmp/again.log" || fail "--model RUN_DIR did not load tile-1's model"
! grep -q "\] babbling" "$tmp/again.log" || fail "--model RUN_DIR babbled: $(grep '\] babbling' "$tmp/again.log" | head -1)"

# The first tile only: the box knows no posture for the ball, which is refused.
"$cubreach" demo --config "$tmp/demo.yaml" --model "$tmp/run" --tiles 1 --json --out "$tmp/box" \
  > "$tmp/box.json" 2> "$tmp/box.log"
status=$?
[[ $status -eq 1 ]] || fail "--tiles 1: exit status $status, not 1: $(grep 'reach 1' "$tmp/box.log")"
grep -q "reach 1/1: not attempted — unreachable" "$tmp/box.log" || fail "--tiles 1: the ball not refused: $(grep 'reach 1' "$tmp/box.log")"
echo "demo_tiles_test: the box alone refuses it: $(grep -o 'unreachable[^;]*' "$tmp/box.log" | head -1 | cut -c1-100)"

#!/usr/bin/env bash
# `cubreach demo --quick` end to end on the simulator: colours, babbling, training, gaze,
# reaching and the report. Checks what the run must leave behind, that its one reach succeeds
# (exit 0 and all_succeeded) within the time the quick run is for, that the paths plot draws
# no target for a marker the task does not control, and that a second run into the same
# folder resumes the babbling instead of redoing it.
set -uo pipefail
cubreach=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "demo_quick_test: $*" >&2; exit 1; }
# In-range points gnuplot draws for the curve titled $3 of script $2 (run in folder $1).
curve_points() {
  (cd "$1" && gnuplot -e "set terminal unknown; set table '$tmp/replay.table'" "$2") 2> /dev/null ||
    return 1
  awk -v t="\"$3\"" '/^# Curve title:/ { on = index($0, t) > 0 } on && $3 == "i" { n++ }
    END { print n + 0 }' "$tmp/replay.table"
}

start=$SECONDS
"$cubreach" demo --quick --json --out "$tmp/run" > "$tmp/summary.out" 2> "$tmp/progress.log"
status=$?
wall=$((SECONDS - start))
[[ $status -eq 0 ]] || fail "exit status $status (0 = the reach succeeded): $(tail -5 "$tmp/progress.log")"
grep -q '"all_succeeded": true' "$tmp/summary.out" || fail "exit 0 but not every reach succeeded"
# The issue's bound is 2 minutes; alone the run takes about 50 s. Beside the rest of the suite
# (ctest -j2 on two cores) it may take twice that, so only a run past 240 s fails.
((wall <= 240)) || fail "the quick demo took ${wall} s"
for f in report.md summary.json model.json babble.dat colors.yaml; do
  [[ -s "$tmp/run/$f" ]] || fail "no $f in the run folder"
done
pngs=$(ls "$tmp/run/plots/"*.png 2>/dev/null | wc -l)
((pngs >= 6)) || fail "only $pngs plots"
ls "$tmp/run/pictures/"reach-01-end-left.png >/dev/null || fail "no end-pose picture"
grep -q '"all_succeeded"' "$tmp/summary.out" || fail "--json printed no summary"
grep -q "babbling: 500 poses in the box" "$tmp/progress.log" || fail "no babbling progress shown"

# The hand markers measured from the run's babbling and the exact kinematics
# (`calibrate hand-markers`) against the scenario's: within 2 mm. The palm faces the table
# in the whole box, never seen by both eyes: not measured, and said so (exit 1).
scenario="$(cd "$(dirname "$0")/../.." && pwd)/config/scenarios/default.yaml"
"$cubreach" calibrate hand-markers --dataset "$tmp/run/babble.dat" > "$tmp/markers.out" 2>&1
[[ $? -eq 1 ]] || fail "calibrate hand-markers: expected exit 1 (the palm unseen): $(cat "$tmp/markers.out")"
grep -q "palm: NOT MEASURED" "$tmp/markers.out" || fail "the unseen palm not flagged: $(cat "$tmp/markers.out")"
measured=$(awk '
  FNR == NR && /name: .*position: \[/ {
    n0 = $0; sub(/.*name: /, "", n0); sub(/,.*/, "", n0)
    p0 = $0; sub(/.*position: \[/, "", p0); sub(/\].*/, "", p0); truth[n0] = p0; next
  }
  FNR == NR { next }
  /^    - \[/ && !/NOT MEASURED/ {
    name = $NF; line = $0; gsub(/.*\[|\].*/, "", line); split(line, p, ", "); split(truth[name], t, ", ")
    if (!(name in truth)) { print "unknown " name; exit }
    d = sqrt((p[1] - t[1]) ^ 2 + (p[2] - t[2]) ^ 2 + (p[3] - t[3]) ^ 2)
    if (d > 0.002) { print name " " d " m off"; exit }
    n++
  }
  END { print n + 0 }' "$scenario" "$tmp/markers.out")
[[ "$measured" == 4 ]] || fail "hand markers: $measured: $(cat "$tmp/markers.out")"

# The paths plot replayed into a table: every point it draws, and none of them at (0, 0) (a
# marker the task does not control has weight 0 and target 0 in the telemetry).
(cd "$tmp/run/plots" && gnuplot -e "set terminal unknown; set table '$tmp/paths.table'" \
  reach-01-paths.gp) 2> /dev/null || fail "gnuplot cannot replay reach-01-paths.gp"
grep -q '^# Curve title: "targets"' "$tmp/paths.table" || fail "the paths plot has no targets"
at_origin=$(awk '$3 == "i" && $1 + 0 == 0 && $2 + 0 == 0' "$tmp/paths.table" | wc -l)
((at_origin == 0)) || fail "the paths plot draws $at_origin points at (0, 0)"
# The table from above: the one ball, reached.
[[ $(curve_points "$tmp/run/plots" table-map.gp reached) == 1 ]] ||
  fail "the table map does not draw the ball as reached"
grep -q "## The table from above" "$tmp/run/report.md" || fail "no table map in report.md"
echo "demo_quick_test: exit $status in ${wall} s, $(grep -o '"succeeded": [0-9]*' "$tmp/summary.out" | head -1)"

# A ball 10 cm to the left of the scenario's, outside the learnt box: refused before the arm
# moves, with the reason, and the hand (simulator truth) stays where it waited. The exact
# kinematics (--oracle) find no posture in the box either, so the refusal is not the model's
# error.
printf 'name: ball-out-of-the-box\nball: {colour: red, radius: 0.04, position: [0.25, 0.0, 0.59]}\n' \
  > "$tmp/far-ball.yaml"
printf 'scenario: %s\n' "$tmp/far-ball.yaml" > "$tmp/far-demo.yaml"
for model in "--model $tmp/run/model.json" --oracle; do
  # shellcheck disable=SC2086  # the model option is two words or one
  "$cubreach" demo --quick --config "$tmp/far-demo.yaml" $model --json --out "$tmp/far" \
    > "$tmp/far.json" 2> "$tmp/far.log"
  status=$?
  [[ $status -eq 1 ]] || fail "far ball ($model): exit status $status, not 1: $(tail -3 "$tmp/far.log")"
  grep -q "reach 1/1: not attempted — unreachable: the model's servo stalls" "$tmp/far.log" ||
    fail "far ball ($model) not refused: $(grep 'reach 1' "$tmp/far.log")"
  # One reach in the summary: its fields, as `--json` prints them (one per line).
  value() { grep -o "\"$1\": [^,]*" "$tmp/far.json" | head -1 | cut -d' ' -f2; }
  [[ $(value steps) == 0 && $(value success) == false && $(value reachable) == false ]] ||
    fail "far ball ($model): steps $(value steps), success $(value success), reachable $(value reachable)"
  grep -q '"refused": "unreachable' "$tmp/far.json" || fail "far ball ($model): no reason in the summary"
  awk -v e="$(value error_px)" -v d="$(value hand_ball_distance_mm)" 'BEGIN { exit !(e > 10 && d > 150) }' ||
    fail "far ball ($model): predicted $(value error_px) px short, the hand $(value hand_ball_distance_mm) mm from the ball"
  [[ $(curve_points "$tmp/far/plots" table-map.gp "refused (unreachable)") == 1 &&
     $(curve_points "$tmp/far/plots" table-map.gp reached) == 0 ]] ||
    fail "far ball ($model): the table map does not draw it as refused"
  rm -rf "$tmp/far"
done
echo "demo_quick_test: the out-of-the-box ball is refused, by the learnt model and by the exact kinematics"

# The table 7 cm higher than the babbling box was chosen for: some moves meet it. Each is
# noticed as a contact (a joint 10° behind its set-point), backed off and given up, and the
# babbling goes on to its last pose (simulator physics, not a model of them).
printf '%s\n' 'name: table-raised' 'table: {top_centre: [0.45, 0.0, 0.62], top_size: [0.6, 1.0]}' \
  'ball: {colour: red, radius: 0.04, position: [0.25, -0.10, 0.66]}' > "$tmp/raised.yaml"
# The workspace guard would keep the arm off a table it knows (the demo gives it the
# scenario's): off here, this is the test of the babbler's own contact detection, the one for
# obstacles no config describes.
printf 'scenario: %s\nquick: {babble_poses: 150}\ncontroller: {workspace_guard: {enabled: false}}\n' \
  "$tmp/raised.yaml" > "$tmp/raised-demo.yaml"
"$cubreach" demo --quick --config "$tmp/raised-demo.yaml" --json --out "$tmp/raised" \
  > "$tmp/raised.json" 2> "$tmp/raised.log"
status=$?
[[ $status -eq 0 || $status -eq 1 ]] || fail "raised table: exit status $status: $(tail -3 "$tmp/raised.log")"
# An error is not a reach's result: too few poses to train a model exit 2, not 1.
printf 'scenario: %s\nquick: {babble_poses: 12}\n' "$tmp/raised.yaml" > "$tmp/tiny-demo.yaml"
"$cubreach" demo --quick --config "$tmp/tiny-demo.yaml" --out "$tmp/tiny" > /dev/null 2> "$tmp/tiny.log"
status=$?
[[ $status -eq 2 ]] || fail "a model that cannot be trained: exit status $status, not 2: $(tail -2 "$tmp/tiny.log")"
grep -q "cubreach: .*babble.dat" "$tmp/tiny.log" || fail "no reason given: $(tail -2 "$tmp/tiny.log")"
rm -rf "$tmp/tiny"
grep -q "babbling: [0-9]* moves stopped by a contact and backed off" "$tmp/raised.log" ||
  fail "raised table: no contact reported: $(grep babbling "$tmp/raised.log" | tail -2)"
contacts=$(grep -o '"contacts": [0-9]*' "$tmp/raised.json" | head -1 | cut -d' ' -f2)
visited=$(grep -o '"visited": [0-9]*' "$tmp/raised.json" | head -1 | cut -d' ' -f2)
((contacts > 0 && visited == 150)) || fail "raised table: $contacts contacts, $visited of 150 poses visited"
echo "demo_quick_test: raised table: $contacts of 150 moves stopped by a contact, babbling went on"
rm -rf "$tmp/raised"

# Babbling with the head moving (a new head posture per pose): the dataset is a version-2 one
# whose rows carry the head the encoders measured, the model learns in the reference view,
# and it reaches the ball (the reach's head at the reference posture).
printf 'babbling: {head_range_deg: [6.0, 0.0, 8.0, 5.0, 5.0, 0.0]}\n' > "$tmp/head-demo.yaml"
"$cubreach" demo --quick --config "$tmp/head-demo.yaml" --json --out "$tmp/head" \
  > "$tmp/head.json" 2> "$tmp/head.log"
status=$?
[[ $status -eq 0 ]] || fail "head moving: exit status $status: $(tail -5 "$tmp/head.log")"
grep -q '^# version: 2$' "$tmp/head/babble.dat" || fail "head moving: the dataset is not version 2"
# Distinct neck yaws (head2, column 19) over the rows, and how far from the reference (the
# header's head_rad, a YAML list of one angle per line) they go.
ref_yaw=$(awk '/^# head_rad:/ { on = 1; next } on && /^#   - / { if (++k == 3) { print $3; exit } }' \
  "$tmp/head/babble.dat")
read -r yaws widest < <(awk -v ref="$ref_yaw" '!/^#/ { if (NF != 22) bad++; n[$19]++;
  d = $19 - ref; if (d < 0) d = -d; if (d > w) w = d }
  END { if (bad) print -1, 0; else print length(n), w * 180 / 3.14159265 }' "$tmp/head/babble.dat")
((yaws > 100)) || fail "head moving: $yaws distinct neck yaws in the rows"
awk -v w="$widest" 'BEGIN { exit !(w > 4 && w < 8.5) }' ||
  fail "head moving: the neck yaw went $widest deg from the reference (asked ±8)"
grep -q "the head moved" "$tmp/head/model.json" || fail "head moving: the model does not say it"
echo "demo_quick_test: head moving: $yaws neck yaws up to $widest deg from the reference; reached"
# The head-free reach: the head stays where the gaze left it (looking at the ball), the model is
# carried into those eyes, and the reach still succeeds; by default the head goes back.
head_offset() { grep -o '"head_from_fixed_deg": [-0-9.e]*' "$1" | head -1 | cut -d' ' -f2; }
fixed_offset=$(head_offset "$tmp/head.json")
awk -v d="$fixed_offset" 'BEGIN { exit !(d != "" && d < 0.5) }' ||
  fail "reach_head fixed: the head ended $fixed_offset deg from the fixed pose"
printf 'controller: {reach_head: current}\n' > "$tmp/current-demo.yaml"
"$cubreach" demo --quick --config "$tmp/current-demo.yaml" --model "$tmp/head/model.json" --json \
  --out "$tmp/current" > "$tmp/current.json" 2> "$tmp/current.log"
status=$?
[[ $status -eq 0 ]] || fail "reach_head current: exit status $status: $(tail -5 "$tmp/current.log")"
current_offset=$(head_offset "$tmp/current.json")
awk -v d="$current_offset" 'BEGIN { exit !(d > 1.0) }' ||
  fail "reach_head current: the head ended $current_offset deg from the fixed pose (not where the gaze left it)"
echo "demo_quick_test: reach_head current: reached with the head $current_offset deg from the fixed pose"
rm -rf "$tmp/head" "$tmp/current"

# Again into the same folder: the dataset is complete, so babbling is resumed, not redone.
"$cubreach" demo --quick --out "$tmp/run" > /dev/null 2> "$tmp/again.log"
status=$?
[[ $status -eq 0 ]] || fail "second run: exit status $status: $(tail -5 "$tmp/again.log")"
grep -q "500 poses already babbled into" "$tmp/again.log" || fail "second run did not resume: $(head -5 "$tmp/again.log")"
echo "demo_quick_test: ok"

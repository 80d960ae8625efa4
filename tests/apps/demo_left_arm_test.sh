#!/usr/bin/env bash
# `cubreach demo --quick --arm left` on the simulator: the left arm, carrying the right hand's
# markers mirrored, babbles its base tile at the mirrored head, learns its model and reaches a
# ball on the left of the table (the scenario's ball mirrored), which the right arm's box does
# not reach. The run must exit 0 with the ball given to "left-base", the palm within 10 mm of
# its pre-grasp point by the simulator's truth (of the left hand); and the learnt folder used
# for the right arm is refused, naming the arm it was learnt with.
set -uo pipefail
cubreach=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "demo_left_arm_test: $*" >&2; exit 1; }

printf 'name: ball-on-the-left\nball: {colour: red, radius: 0.04, position: [0.25, 0.10, 0.59]}\n' \
  > "$tmp/ball.yaml"
printf 'scenario: %s\n' "$tmp/ball.yaml" > "$tmp/demo.yaml"

start=$SECONDS
"$cubreach" demo --config "$tmp/demo.yaml" --quick --arm left --json --out "$tmp/run" \
  > "$tmp/run.json" 2> "$tmp/run.log"
status=$?
wall=$((SECONDS - start))
[[ $status -eq 0 ]] || fail "exit status $status (0 = the reach succeeded): $(grep -E 'reach|training.*done|cubreach:' "$tmp/run.log")"
python3 - "$tmp/run.json" <<'PY' || fail "the summary does not hold the left arm's reach"
import json, sys
s = json.load(open(sys.argv[1]))
r = s["reaches"][0]
assert s["result"]["all_succeeded"], s["result"]
assert r["tile"] == "left-base", r.get("tile")
assert r["hand_target_distance_mm"] is not None and r["hand_target_distance_mm"] < 10.0, r
assert s["joint_names"][0] == "l_shoulder_pitch", s["joint_names"]
PY
grep -q "babbling left-base" "$tmp/run.log" || fail "the left arm's tile was not babbled"
echo "demo_left_arm_test: learnt the left arm's base tile and reached the ball in ${wall} s: $(grep 'reach 1/1' "$tmp/run.log" | sed 's/.*— //')"

# The left arm's model given to the right arm: refused before anything moves (exit 2).
"$cubreach" demo --config "$tmp/demo.yaml" --quick --arm right --model "$tmp/run" --out "$tmp/wrong" \
  > /dev/null 2> "$tmp/wrong.log"
status=$?
[[ $status -eq 2 ]] || fail "the left arm's model for the right arm: exit $status, not 2"
grep -q "learnt with l_shoulder_pitch" "$tmp/wrong.log" ||
  fail "the refusal does not name the arm: $(tail -2 "$tmp/wrong.log")"
echo "demo_left_arm_test: the left arm's model is refused for the right arm"

#!/usr/bin/env bash
# `cubreach demo --quick` end to end on the simulator: colours, babbling, training, gaze,
# reaching and the report. Checks what the run must leave behind, the exit status contract
# (0 = every reach succeeded, 1 = a reach failed and the report says so, anything else is an
# error), and that a second run into the same folder resumes the babbling instead of redoing it.
# Whether the reach succeeds is the summary's all_succeeded; it is printed, not asserted here
# (see the closing note of issue 7: the quick reach does not converge yet).
set -uo pipefail
cubreach=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "demo_quick_test: $*" >&2; exit 1; }

"$cubreach" demo --quick --json --out "$tmp/run" > "$tmp/summary.out" 2> "$tmp/progress.log"
status=$?
[[ $status -eq 0 || $status -eq 1 ]] || fail "exit status $status: $(tail -5 "$tmp/progress.log")"
for f in report.md summary.json model.json babble.dat colors.yaml; do
  [[ -s "$tmp/run/$f" ]] || fail "no $f in the run folder"
done
pngs=$(ls "$tmp/run/plots/"*.png 2>/dev/null | wc -l)
((pngs >= 6)) || fail "only $pngs plots"
ls "$tmp/run/pictures/"reach-01-end-left.png >/dev/null || fail "no end-pose picture"
grep -q '"all_succeeded"' "$tmp/summary.out" || fail "--json printed no summary"
grep -q "babbling: 250 poses in the box" "$tmp/progress.log" || fail "no babbling progress shown"
if [[ $status -eq 0 ]]; then
  grep -q '"all_succeeded": true' "$tmp/summary.out" || fail "exit 0 but not every reach succeeded"
else
  grep -q '"all_succeeded": false' "$tmp/summary.out" || fail "exit 1 but every reach succeeded"
fi
echo "demo_quick_test: exit $status, $(grep -o '"succeeded": [0-9]*' "$tmp/summary.out" | head -1)"

# Again into the same folder: the dataset is complete, so babbling is resumed, not redone.
"$cubreach" demo --quick --out "$tmp/run" > /dev/null 2> "$tmp/again.log"
status=$?
[[ $status -eq 0 || $status -eq 1 ]] || fail "second run: exit status $status: $(tail -5 "$tmp/again.log")"
grep -q "250 poses already in" "$tmp/again.log" || fail "second run did not resume: $(head -5 "$tmp/again.log")"
echo "demo_quick_test: ok"

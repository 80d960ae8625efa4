#!/usr/bin/env bash
# `cubreach can ...` end to end (run through tests/vcan/run-in-uml.sh):
#   tests/can/cli_test.sh CUBREACH SOURCE_DIR [--host-only]
# load: the budget figures and the refusal; serve-boards on vcan0/vcan1 in front of fake joint
# groups; discover (bootloader broadcast); cansend/canplayer drive board 1 and `cubreach can
# dump` shows its POSITION broadcasts converging; a clean stop on SIGINT with the counters.
# --host-only (a host without vcan): the parts that need no CAN interface, and the error that
# says how to get one.
set -euo pipefail
cubreach=$1
src=$2
host_only=${3:-}
config=$src/config/can/vcan-right-arm-head.yaml
tmp=$(mktemp -d "${TMPDIR:-/tmp}/cubreach-cli.XXXXXX")
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  rm -rf "$tmp"
}
trap cleanup EXIT
fail() { echo "cli_test: FAILED: $*" >&2; exit 1; }

# --- load ----------------------------------------------------------------------------------
"$cubreach" can load --config "$config" > "$tmp/load.txt"
grep -q "^vcan0: 7 joints on 4 boards: 1400.0 command + 800.0 broadcast + 4.8 status = 2204.8 frames/s, 29.8 %" "$tmp/load.txt" \
  || fail "load figures: $(cat "$tmp/load.txt")"
grep -q "^vcan1: 9 joints on 5 boards" "$tmp/load.txt" || fail "head bus: $(cat "$tmp/load.txt")"
sed 's/command_period_s: 0.005/command_period_s: 0.001/' "$config" > "$tmp/busy.yaml"
set +e
"$cubreach" can load --config "$tmp/busy.yaml" > /dev/null 2> "$tmp/busy.err"
status=$?
set -e
[[ $status -eq 2 ]] || fail "an over-budget config should exit 2 (configuration error), got $status"
grep -q "busy.yaml:.*command_period_s: bus vcan0 over its load budget" "$tmp/busy.err" \
  || fail "refusal message: $(cat "$tmp/busy.err")"
echo "cli_test: load ok"

if [[ "$host_only" == "--host-only" ]]; then
  set +e
  "$cubreach" can dump --iface vcan0 --count 1 > /dev/null 2> "$tmp/nocan.err"
  status=$?
  set -e
  [[ $status -ne 0 ]] || fail "dump without CAN should fail"
  grep -q "run-in-uml.sh" "$tmp/nocan.err" || fail "no-CAN message: $(cat "$tmp/nocan.err")"
  echo "cli_test: host-only part passed"
  exit 0
fi

# --- serve-boards ----------------------------------------------------------------------------
"$cubreach" can serve-boards --config "$config" --duration 120 > "$tmp/serve.log" 2>&1 &
serve=$!
pids+=("$serve")
for _ in $(seq 100); do grep -q "Ctrl-C stops" "$tmp/serve.log" && break; sleep 0.2; done
grep -q "serving boards 1 2 3 4 on vcan0" "$tmp/serve.log" || fail "serve-boards: $(cat "$tmp/serve.log")"
grep -q "serving boards 1 2 3 5 6 on vcan1" "$tmp/serve.log" || fail "serve-boards: $(cat "$tmp/serve.log")"

# --- discover (on the head's bus: it stops those boards, as on the robot) ---------------------
"$cubreach" can discover --iface vcan1 > "$tmp/discover.txt"
[[ $(grep -c "MC4 (4DC) firmware 1.87 build 42" "$tmp/discover.txt") -eq 5 ]] \
  || fail "discover: $(cat "$tmp/discover.txt")"

# --- drive board 1 axis 0 with can-utils; watch with cubreach can dump -------------------------
printf '(0.000000) vcan0 %s\n' 001#4905000000 001#1E007D 001#203200 001#220000 001#243505 \
  001#260000 001#280D00 001#2A3505 001#5B0106 > "$tmp/setup.log"
canplayer -t -I "$tmp/setup.log"
cansend vcan0 001#0901              # SET_CONTROL_MODE position
cansend vcan0 001#1BC40900006400    # POSITION_MOVE to 2500 ticks at 100 (x10 ticks/s)
sleep 2
"$cubreach" can dump --iface vcan0 --duration 1 > "$tmp/dump.txt"
grep -q "POSITION board 1: 2500 " "$tmp/dump.txt" || fail "board 1 not at 2500: $(grep 'board 1' "$tmp/dump.txt" | tail -3)"
grep -q "^  111: " "$tmp/dump.txt" || fail "dump summary: $(tail -5 "$tmp/dump.txt")"
grep -q "(0 malformed)" "$tmp/dump.txt" || fail "dump: $(tail -5 "$tmp/dump.txt")"

kill -INT "$serve"
wait "$serve" || fail "serve-boards did not stop cleanly on SIGINT"
pids=()
grep -q "^boards: .* ticks" "$tmp/serve.log" || fail "no final counters: $(tail -3 "$tmp/serve.log")"
echo "cli_test: serve-boards, discover, cansend/canplayer, dump ok"

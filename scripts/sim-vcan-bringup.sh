#!/usr/bin/env bash
# The simulated robot PC in one command (issue 8, docs/daemon.md "Simulated vcan bring-up"):
# vcan0 and vcan1 up, the simulator serving the virtual iCub boards on them and publishing its
# stereo pairs to shared memory, cubreachd on config/icub-sim-vcan.yaml (its cameras those
# pairs, its colours learnt once into runs/sim-vcan/), then how to command it: babble, train,
# track, reach as on the robot.
#
#   scripts/sim-vcan-bringup.sh [--build DIR] [--socket PATH] [--shm NAME] [--check]
#                               [--robot-config FILE] [--run "CMD; CMD; ..."]
#
#   --build DIR    where cubreach and cubreachd are (default: build, the release preset's)
#   --socket PATH  the daemon's control socket (default: RUN_DIR/cubreachd.sock), so that it
#                  runs as an ordinary user
#   --shm NAME     the frame ring (default /cubreach-sim, the `shm` camera's default)
#   --check        hold the arm, show the status, stop everything and exit (non-interactive)
#   --robot-config FILE
#                  the robot (its buses, boards, addresses, encoders, limits) of another
#                  daemon config, e.g. config/icub.yaml: its interfaces are brought up as vcan
#                  under their own names, the simulator serves its boards (with the left arm
#                  when it has one) and the daemon runs config/icub-sim-vcan.yaml with that
#                  robot section instead of its own
#   --camera-rate HZ, --wake-ms MS
#                  the simulator's eyes at HZ frames a second (default the scenario's 30) and
#                  its boards' ticks run every MS ms (default 1): less CPU where one CPU runs
#                  everything (user-mode Linux)
#   --run "CMDS"   perform these `cubreach ctl` commands in turn, each waited for and reported
#                  on one PASS/FAIL line, then stop everything; exit 1 if one failed. Commands:
#                  hold, idle, status, ball aside|back, babble N, train, track (until the ball
#                  is seen), reach (until it ends; its outcome printed), record start|stop.
#                  A fault during a step (a stall of this machine) is shown, acknowledged with
#                  hold, and the step tried again (at most 5 times; babbling goes on with the
#                  poses left, at most 12 times).
#
# Without --check or --run it runs until Ctrl-C, then stops the daemon (the arm to its safe
# state) and the simulator. Logs and the daemon's config are in RUN_DIR (printed).
#
# vcan: interfaces that exist and are up are used as they are; otherwise, as root (or with
# CAP_NET_ADMIN), scripts/vcan-up.sh creates them with `ip link`. On a kernel without CAN (as on
# the development and CI machines) run the whole thing inside user-mode Linux:
#   tests/vcan/run-in-uml.sh --timeout 600 -- scripts/sim-vcan-bringup.sh --check
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
build=$src/build
socket=""
shm=/cubreach-sim
check=0
robot_config=""
steps=""
camera_rate=""
wake_ms=1
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build=$(cd "$2" && pwd); shift 2 ;;
    --socket) socket=$2; shift 2 ;;
    --shm) shm=$2; shift 2 ;;
    --check) check=1; shift ;;
    --robot-config) robot_config=$(cd "$(dirname "$2")" && pwd)/$(basename "$2"); shift 2 ;;
    --run) steps=$2; shift 2 ;;
    --camera-rate) camera_rate=$2; shift 2 ;;
    --wake-ms) wake_ms=$2; shift 2 ;;
    -h|--help) sed -n '2,40p' "$0"; exit 0 ;;
    *) echo "sim-vcan-bringup.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
say() { echo "sim-vcan-bringup: $*"; }
die() { echo "sim-vcan-bringup: $*" >&2; exit 1; }
cubreach=$build/bin/cubreach
cubreachd=$build/bin/cubreachd
for exe in "$cubreach" "$cubreachd"; do
  [[ -x "$exe" ]] || die "no $exe: build it first (cmake --preset release && cmake --build --preset release --target cubreach cubreachd), or give --build DIR"
done

# The top-level `robot:` block of a YAML config (to the next top-level key), and the rest.
robot_block() { awk '/^robot:/ { on = 1; print; next } on && /^[a-z_]+:/ { on = 0 } on' "$1"; }
without_robot_block() { awk '/^robot:/ { skip = 1; next } skip && /^[a-z_]+:/ { skip = 0 } !skip' "$1"; }

# --- the buses: vcan0 (right arm) and vcan1 (head, torso) of config/icub-sim-vcan.yaml, or
# those --robot-config names -----------------------------------------------------------------------
ifaces=(vcan0 vcan1)
can_config=$src/config/can/vcan-right-arm-head.yaml
if [[ -n "$robot_config" ]]; then
  [[ -f "$robot_config" ]] || die "--robot-config $robot_config: no such file"
  # (no process substitution: user-mode Linux has no /dev/fd)
  read -r -a ifaces <<< "$(robot_block "$robot_config" | sed -n 's/^ *- interface: *\([^ #]*\).*/\1/p' | tr '\n' ' ')"
  [[ ${#ifaces[@]} -gt 0 ]] || die "--robot-config $robot_config: no buses (robot.options.buses[].interface)"
  can_config=$robot_config
fi
missing=()
for i in "${ifaces[@]}"; do
  ip link show dev "$i" 2>/dev/null | grep -q "UP" || missing+=("$i")
done
if [[ ${#missing[@]} -gt 0 ]]; then
  if [[ "$(id -u)" == 0 ]] || { command -v capsh >/dev/null && capsh --print | grep -q cap_net_admin; }; then
    "$src/scripts/vcan-up.sh" "${missing[@]}" || die "could not bring up ${missing[*]} (see above).
  On a kernel without CAN run this inside user-mode Linux, which has vcan:
  $src/tests/vcan/run-in-uml.sh --timeout 600 -- $0 --check"
  else
    die "${missing[*]} missing or down. Bring them up as root: sudo $src/scripts/vcan-up.sh
  (a kernel with vcan), or run this inside user-mode Linux, which has them:
  $src/tests/vcan/run-in-uml.sh --timeout 600 -- $0 --check"
  fi
fi

run=$(mktemp -d "${TMPDIR:-/tmp}/cubreach-bringup.XXXXXX")
[[ -n "$socket" ]] || socket=$run/cubreachd.sock
config=$run/cubreachd.yaml
# The repository's config with a socket and a recordings folder this user may create (and, as
# root, the loop at SCHED_FIFO 60; the boards' thread below gets 70 where permitted).
priority=0
[[ "$(id -u)" != 0 ]] || priority=60
{ if [[ -n "$robot_config" ]]; then
    # Everything but the robot from the simulator's config; the robot from the other one.
    without_robot_block "$src/config/icub-sim-vcan.yaml"
    printf '\n# The robot of %s:\n' "$robot_config"
    robot_block "$robot_config"
  else
    cat "$src/config/icub-sim-vcan.yaml"
  fi | sed "s/^  priority: 0$/  priority: $priority/"
  printf '\ncontrol:\n  socket: %s\nrecording:\n  dir: %s\n' "$socket" "$run/recordings"; } > "$config"
# The scenario: the ball held in place; the left arm simulated when the robot has one.
scenario=$src/config/scenarios/ball-fixed-on-table.yaml
extra=""
! grep -q "^ *left_arm:" "$config" || extra+=$'robot: {left_arm: true}\n'
[[ -z "$camera_rate" ]] || extra+="cameras: {rate_hz: $camera_rate}"$'\n'
if [[ -n "$extra" ]]; then
  scenario=$run/scenario.yaml
  { cat "$src/config/scenarios/ball-fixed-on-table.yaml"; printf '%s' "$extra"; } > "$scenario"
fi

sim_pid=""; daemon_pid=""
stop_all() {
  if [[ -n "$daemon_pid" ]] && kill -0 "$daemon_pid" 2>/dev/null; then
    kill -TERM "$daemon_pid"; wait "$daemon_pid" || true
  fi
  if [[ -n "$sim_pid" ]] && kill -0 "$sim_pid" 2>/dev/null; then
    kill -INT "$sim_pid"; wait "$sim_pid" || true
  fi
}
trap stop_all EXIT
trap 'exit 0' INT TERM

# --- the simulator: the world behind the boards, its frames in shared memory -------------------
# The scenario holds the ball in place; the operator takes it aside for the babbling
# (kill -USR1 the simulator) and puts it back for the reaching (kill -USR2), docs/sim.md.
(cd "$src" && exec "$cubreach" sim --scenario "$scenario" --can "$(IFS=,; echo "${ifaces[*]}")" \
   --can-config "$can_config" --shm "$shm" --rt-priority 70 --wake-ms "$wake_ms") > "$run/sim.log" 2>&1 &
sim_pid=$!
for _ in $(seq 300); do
  grep -q "Ctrl-C stops" "$run/sim.log" && break
  kill -0 "$sim_pid" 2>/dev/null || die "the simulator stopped: $(cat "$run/sim.log")"
  sleep 0.2
done
grep -q "Ctrl-C stops" "$run/sim.log" || die "the simulator did not start in 60 s: $(cat "$run/sim.log")"
sed 's/^/  sim: /' "$run/sim.log"

# --- the daemon ----------------------------------------------------------------------------------
# Its colour database (once): the demo's colour learning from rendered views, nothing else.
if [[ ! -s "$src/runs/sim-vcan/colors.yaml" ]]; then
  (cd "$src" && "$cubreach" demo --colours-only --out runs/sim-vcan) > "$run/colours.log" 2>&1 ||
    die "learning the colours failed: $(tail -3 "$run/colours.log")"
fi
(cd "$src" && exec "$cubreachd" --config "$config") > "$run/cubreachd.log" 2>&1 &
daemon_pid=$!
ctl() { "$cubreach" ctl --socket "$socket" "$@"; }
ready=0
for _ in $(seq 300); do
  kill -0 "$daemon_pid" 2>/dev/null || die "cubreachd stopped: $(tail -20 "$run/cubreachd.log")"
  if status=$(ctl status 2>/dev/null) && ! grep -q '"enabled": false' <<< "$status"; then
    ready=1; break
  fi
  sleep 0.2
done
[[ $ready -eq 1 ]] || die "cubreachd did not enable its joint groups in 60 s: $(tail -20 "$run/cubreachd.log")"
say "cubreachd (pid $daemon_pid) runs on the simulator (pid $sim_pid) through $(IFS=/; echo "${ifaces[*]}")"

if [[ $check -eq 1 ]]; then
  # The daemon waits for every board before its first cycle (docs/daemon.md): it must not
  # start in FAULT. A fault a few cycles later is a stall of this machine (under user-mode
  # Linux one CPU runs the simulator, its renderer and the daemon: a board looks silent for
  # 15 ms); it is shown, and the one hold below acknowledges it once the board speaks again.
  grep -q "no broadcast within" "$run/cubreachd.log" &&
    die "cubreachd started in FAULT: $(grep "no broadcast within" "$run/cubreachd.log")"
  first_fault=$(sed -n 's/.*\[rt\] fault at cycle \([0-9]*\):.*/\1/p' "$run/cubreachd.log" | head -1)
  [[ "$first_fault" != 0 ]] ||
    die "cubreachd started in FAULT: $(grep "fault at cycle" "$run/cubreachd.log" | head -3)"
  [[ -z "$first_fault" ]] ||
    say "a fault after the start (a stall, not the start): $(grep "fault at cycle" "$run/cubreachd.log" | head -1)"
  ctl hold | grep -q '"state": "HOLD"' || die "hold refused: $(ctl hold 2>&1; ctl status)"
  ctl status
  say "check passed: HOLD through the virtual boards; stopping"
  exit 0
fi

if [[ -n "$steps" ]]; then
  # The daemon's state and the values at the JSON pointers given (state, values[]): `ctl
  # status`, or with `wait ARGS...` (poll=(wait --while STATE ...)) after `ctl wait` has waited
  # in one process (a process each poll costs seconds of CPU under user-mode Linux, beside the
  # simulator's boards).
  poll() {
    local args=(--get /state) out
    while [[ $# -gt 0 && "$1" != wait ]]; do args+=(--get "$1"); shift; done
    [[ $# -gt 0 ]] || set -- status
    out=$(ctl "${args[@]}" "$@" 2>/dev/null) || true
    [[ -n "$out" ]] || out="?"
    mapfile -t values <<< "$out"
    state=${values[0]}
    values=("${values[@]:1}")
  }
  # One step; prints what it did on success (status 0), why not otherwise. A fault leaves
  # status 3 (the caller holds the arm and tries again).
  perform() {
    local cmd=$1 word
    read -r -a word <<< "$cmd"
    case "${word[0]}" in
      ball)
        # The operator's hands: the simulator behind vcan moves the ball on a signal.
        local signal said_before
        case "${word[1]:-}" in
          aside) signal=USR1 ;;
          back) signal=USR2 ;;
          *) echo "expected: ball aside|back"; return 2 ;;
        esac
        said_before=$(grep -c "ball ${word[1]}" "$run/sim.log" || true)
        kill -"$signal" "$sim_pid"
        local deadline=$((SECONDS + 10))
        while (($(grep -c "ball ${word[1]}" "$run/sim.log" || true) <= said_before)) &&
              ((SECONDS < deadline)); do sleep 0.2; done
        (($(grep -c "ball ${word[1]}" "$run/sim.log" || true) > said_before)) ||
          { echo "the simulator did not move the ball"; return 1; }
        grep "ball ${word[1]}" "$run/sim.log" | tail -1 ;;
      babble)
        # A fault while babbling (a stall of this machine) ends that babble; the arm is held
        # again and the rest babbled (the dataset resumes), up to 12 times.
        [[ ${#word[@]} -eq 2 && ${word[1]} =~ ^[0-9]+$ ]] || { echo "expected: babble N"; return 2; }
        local limit=$((word[1] * 2 + 120)) before target faults=0 attempt
        poll /activity/dataset/poses
        before=${values[0]}
        [[ $before =~ ^[0-9]+$ ]] || before=0
        target=$((before + word[1]))
        for attempt in $(seq 12); do
          ctl babble $((target - before)) > /dev/null 2>&1 || true
          poll /activity/dataset/poses wait --while BABBLING --timeout "$limit"
          [[ ${values[0]:-} =~ ^[0-9]+$ ]] && before=${values[0]}
          [[ "$state" == FAULT ]] || break
          faults=$((faults + 1))
          say "fault while babbling ($before of $target poses): hold, then the rest"
          ctl hold > /dev/null 2>&1 || true
          ((before < target)) || break
        done
        [[ "$state" != BABBLING ]] || { echo "still babbling after $limit s"; return 1; }
        [[ "$state" != FAULT ]] || return 3
        ((before - (target - word[1]) >= word[1] * 9 / 10)) ||
          { echo "only $((before - (target - word[1]))) of ${word[1]} poses babbled ($faults faults)"; return 1; }
        echo "$((before - (target - word[1]))) poses babbled ($faults stall faults on the way), $before in the dataset, state $state" ;;
      train)
        ctl train > /dev/null 2>&1 || { poll; [[ "$state" != FAULT ]] || return 3; echo "refused (state $state)"; return 1; }
        poll /activity/model/worst_check_rmse_px wait --while TRAINING --timeout 600
        [[ "$state" != FAULT ]] || return 3
        [[ "$state" == READY ]] || { echo "state $state after training"; return 1; }
        echo "READY, held-out ${values[0]} px (worst network)" ;;
      track)
        ctl track > /dev/null 2>&1 || { poll; [[ "$state" != FAULT ]] || return 3; echo "refused (state $state)"; return 1; }
        poll /activity/ball/p_root_m wait --while TRACKING --until /activity/ball --timeout 60
        [[ "$state" != FAULT ]] || return 3
        [[ "$state" == TRACKING && -n "${values[0]:-}" ]] || { echo "the ball not found in 60 s (state $state)"; return 1; }
        echo "the ball at ${values[0]} m (root frame)" ;;
      reach)
        ctl reach > /dev/null 2>&1 || { poll; [[ "$state" != FAULT ]] || return 3; echo "refused (state $state)"; return 1; }
        poll /activity/last_reach /activity/servo/error_px /activity/servo/elapsed_s \
          wait --while REACHING --timeout 180
        [[ "$state" != FAULT ]] || return 3
        echo "${values[0]}, servo error ${values[1]} px after ${values[2]} s, state $state" ;;
      *)
        local out
        out=$(ctl "${word[@]}" 2>&1) || { poll; [[ "$state" != FAULT ]] || return 3; tail -1 <<< "$out"; return 1; }
        poll
        [[ "$state" != FAULT ]] || return 3
        echo "state $state" ;;
    esac
  }
  failed=0
  IFS=';' read -r -a commands <<< "$steps"
  for raw in "${commands[@]}"; do
    cmd=$(sed 's/^ *//; s/ *$//' <<< "$raw")
    [[ -n "$cmd" ]] || continue
    for attempt in 1 2 3 4 5; do
      set +e
      said=$(perform "$cmd")
      code=$?
      set -e
      [[ $code -eq 3 ]] || break
      poll /fault/description
      say "fault during '$cmd' (attempt $attempt): ${values[0]}; hold, then again"
      said="a fault each time, the last: ${values[0]}"
      code=1
      ctl hold > /dev/null 2>&1 || true
    done
    if [[ $code -eq 0 ]]; then
      printf 'PASS  %-16s %s\n' "$cmd" "$said"
    else
      printf 'FAIL  %-16s %s\n' "$cmd" "$said"
      failed=1
      break
    fi
  done
  [[ $failed -eq 0 ]] || die "--run stopped at the first failure; logs: $run"
  say "--run passed; stopping"
  exit 0
fi

cat <<USAGE
Command it (another shell, same machine):
  $cubreach ctl --socket $socket status
  $cubreach ctl --socket $socket hold          # position hold at the measured pose
  kill -USR1 $sim_pid                          # the ball aside, out of the arm's way
  $cubreach ctl --socket $socket babble 1200   # real time, ~10 min; into runs/sim-vcan/babble.dat
  $cubreach ctl --socket $socket train         # -> READY; runs/sim-vcan/model.json
  $cubreach ctl --socket $socket track         # the arm to the servo's start, the head searches
  kill -USR2 $sim_pid                          # the ball back: the head centres it
  $cubreach ctl --socket $socket reach         # the palm to the ball
  $cubreach ctl --socket $socket idle
  $cubreach ctl --socket $socket record start  # into $run/recordings; record stop
  $cubreach ctl --socket $socket shutdown
  $cubreach camera grab --shm $shm --count 3 --save $run/pairs   # the simulator's stereo pairs
Logs: $run/sim.log, $run/cubreachd.log. Ctrl-C stops the daemon and the simulator.
USAGE
wait "$daemon_pid" || true
daemon_pid=""

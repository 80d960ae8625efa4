#!/usr/bin/env bash
# The simulated robot PC in one command (issue 8, docs/daemon.md "Simulated vcan bring-up"):
# vcan0 and vcan1 up, the simulator serving the virtual iCub boards on them and publishing its
# stereo pairs to shared memory, cubreachd on config/icub-sim-vcan.yaml (its cameras those
# pairs, its colours learnt once into runs/sim-vcan/), then how to command it: babble, train,
# track, reach as on the robot.
#
#   scripts/sim-vcan-bringup.sh [--build DIR] [--socket PATH] [--shm NAME] [--check]
#
#   --build DIR    where cubreach and cubreachd are (default: build, the release preset's)
#   --socket PATH  the daemon's control socket (default: RUN_DIR/cubreachd.sock), so that it
#                  runs as an ordinary user
#   --shm NAME     the frame ring (default /cubreach-sim, the `shm` camera's default)
#   --check        hold the arm, show the status, stop everything and exit (non-interactive)
#
# Without --check it runs until Ctrl-C, then stops the daemon (the arm to its safe state) and
# the simulator. Logs and the daemon's config are in RUN_DIR (printed).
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
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build=$(cd "$2" && pwd); shift 2 ;;
    --socket) socket=$2; shift 2 ;;
    --shm) shm=$2; shift 2 ;;
    --check) check=1; shift ;;
    -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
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

# --- vcan0 (right arm) and vcan1 (head, torso): the buses of config/icub-sim-vcan.yaml --------
ifaces=(vcan0 vcan1)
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
{ sed "s/^  priority: 0$/  priority: $priority/" "$src/config/icub-sim-vcan.yaml"
  printf '\ncontrol:\n  socket: %s\nrecording:\n  dir: %s\n' "$socket" "$run/recordings"; } > "$config"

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
(cd "$src" && exec "$cubreach" sim --scenario config/scenarios/ball-fixed-on-table.yaml --can vcan0,vcan1 \
   --can-config config/can/vcan-right-arm-head.yaml --shm "$shm" --rt-priority 70) > "$run/sim.log" 2>&1 &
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
say "cubreachd (pid $daemon_pid) runs on the simulator (pid $sim_pid) through vcan0/vcan1"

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

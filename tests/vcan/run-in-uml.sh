#!/usr/bin/env bash
# Runs a command where the SocketCAN interfaces vcan0 and vcan1 exist.
#
#   tests/vcan/run-in-uml.sh [options] [--] COMMAND [ARGS...]
#
# On a host whose kernel has vcan and where we may create interfaces (root or CAP_NET_ADMIN),
# the command runs directly after the interfaces are brought up. Otherwise (a kernel built
# without CAN, like the development and CI machines) it boots Debian's user-mode Linux kernel
# (/usr/bin/linux.uml, package user-mode-linux) with the host file system as its root
# (hostfs), loads the CAN modules into it, creates the interfaces, and runs the command inside,
# with the same environment and working directory. The command's output is printed and its
# exit status is this script's exit status.
#
# Options:
#   --timeout SECONDS      hard limit for the whole run, boot included (default 150, or
#                          $CUBREACH_UML_TIMEOUT); a run that exceeds it exits with 124.
#   --ifaces "vcan0 vcan1" interfaces to create (default, or $CUBREACH_VCAN_IFACES).
#   --mode auto|host|uml   force a route (default auto, or $CUBREACH_VCAN_MODE).
#   --host-only-args ARGS  when no vcan is available on the host, do not boot user-mode Linux
#                          but run COMMAND on the host with ARGS appended (word-split). Used
#                          for AddressSanitizer builds: ASan cannot run inside user-mode Linux
#                          (its 512 GiB user address space cannot hold ASan's fixed shadow
#                          mapping at [0x7fff8000, 0x10007fff8000)), so those builds run the
#                          tests that need no vcan (e.g. --gtest_filter=Memory/*) on the host.
#
# Exit status: the command's; 124 on timeout; 125 when the harness itself failed (missing
# user-mode-linux, a guest that did not report), with the reason on stderr.
set -u

timeout_s="${CUBREACH_UML_TIMEOUT:-150}"
ifaces="${CUBREACH_VCAN_IFACES:-vcan0 vcan1}"
mode="${CUBREACH_VCAN_MODE:-auto}"
host_only_args=""
have_host_only=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --timeout) timeout_s="$2"; shift 2 ;;
    --ifaces) ifaces="$2"; shift 2 ;;
    --mode) mode="$2"; shift 2 ;;
    --host-only-args) host_only_args="$2"; have_host_only=1; shift 2 ;;
    --) shift; break ;;
    -*) echo "run-in-uml.sh: unknown option $1" >&2; exit 125 ;;
    *) break ;;
  esac
done
if [[ $# -eq 0 ]]; then
  echo "usage: run-in-uml.sh [--timeout S] [--ifaces LIST] [--mode auto|host|uml] [--host-only-args ARGS] COMMAND [ARGS...]" >&2
  exit 125
fi

say() { echo "run-in-uml.sh: $*" >&2; }

# --- Route 1: the host has vcan and we may administer interfaces. ---------------------------
host_vcan_ready() {
  [[ "$(id -u)" == 0 ]] || return 1
  command -v ip >/dev/null || return 1
  modprobe -q vcan 2>/dev/null || true
  modprobe -q can_raw 2>/dev/null || true
  modprobe -q sch_plug 2>/dev/null || true
  local i
  for i in $ifaces; do
    if ! ip link show dev "$i" >/dev/null 2>&1; then
      ip link add dev "$i" type vcan 2>/dev/null || return 1
    fi
    ip link set "$i" up 2>/dev/null || return 1
  done
  return 0
}

if [[ "$mode" == host ]] || { [[ "$mode" == auto ]] && host_vcan_ready; }; then
  if [[ "$mode" == host ]] && ! host_vcan_ready; then
    say "--mode host, but the host cannot provide: $ifaces"
    exit 125
  fi
  exec timeout -k 5 "$timeout_s" "$@"
fi

if [[ $have_host_only -eq 1 ]]; then
  say "no vcan on this host; this build cannot run inside user-mode Linux (AddressSanitizer" \
      "needs a shadow mapping up to 0x10007fff8000, beyond UML's 512 GiB user address space)," \
      "so running only the tests that need no vcan, on the host: $* $host_only_args"
  # shellcheck disable=SC2086
  exec timeout -k 5 "$timeout_s" "$@" $host_only_args
fi

# --- Route 2: boot user-mode Linux with the host file system as root. -----------------------
uml=/usr/bin/linux.uml
if [[ ! -x "$uml" ]]; then
  say "this kernel has no vcan and $uml is missing: apt-get install user-mode-linux kmod can-utils iproute2"
  exit 125
fi
moddir=$(ls -d /usr/lib/uml/modules/*/kernel 2>/dev/null | head -n 1)
if [[ -z "$moddir" ]]; then
  say "no CAN modules for user-mode Linux under /usr/lib/uml/modules/ (package user-mode-linux)"
  exit 125
fi
if ! command -v insmod >/dev/null && [[ ! -x /usr/sbin/insmod ]]; then
  say "insmod is missing: apt-get install kmod"
  exit 125
fi

work=$(mktemp -d "${TMPDIR:-/tmp}/cubreach-uml.XXXXXX") || { say "cannot create a scratch folder"; exit 125; }
cleanup() { [[ "${CUBREACH_UML_KEEP:-0}" == 1 ]] || rm -rf "$work"; }
trap cleanup EXIT

# The guest's PID 1 re-creates our environment and working folder.
export -p | grep -v -E '^declare -x (PWD|OLDPWD|SHLVL|_)=' > "$work/env.sh"
printf '%q ' "$@" > "$work/cmd.sh"
inner_timeout=$((timeout_s > 30 ? timeout_s - 15 : timeout_s * 2 / 3))

# Paths under /tmp are hidden by the guest's tmpfs on /tmp: mount them again from the host,
# each by its top folder under /tmp (a checkout in /tmp/X has its sources beside its build).
remount=""
for p in "$work" "$PWD" "$(dirname "$(command -v "$1" 2>/dev/null || echo "$1")")"; do
  case "$p" in
    /tmp/*)
      top=${p#/tmp/}
      top=/tmp/${top%%/*}
      case " $remount " in *" $(printf '%q' "$top") "*) ;; *) remount+=" $(printf '%q' "$top")" ;; esac
      ;;
  esac
done

cat > "$work/init.sh" <<INIT
#!/bin/bash
# PID 1 of the user-mode Linux guest (written by tests/vcan/run-in-uml.sh).
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
finish() { sync; poweroff -f; }
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev 2>/dev/null
mkdir -p /dev/shm /dev/pts
mount -t tmpfs tmpfs /dev/shm
mount -t devpts devpts /dev/pts 2>/dev/null
mount -t tmpfs tmpfs /tmp
mount -t tmpfs tmpfs /run
for p in $remount; do mkdir -p "\$p" && mount -t hostfs none "\$p" -o "\$p"; done
{
  for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko \
           drivers/net/can/vcan.ko net/sched/sch_plug.ko; do
    insmod "$moddir/\$m" || echo "guest: insmod \$m failed"
  done
  ip link set lo up
  # One CPU runs every thread of the guest, and the host's time away from it is charged to
  # the thread that was running: the kernel's real-time throttling (SCHED_FIFO threads get
  # 95% of each second) then stopped the simulator's boards and the daemon's loop together
  # for up to 50 ms, which the daemon rightly takes for silent boards. On the robot the
  # boards are hardware of their own; the test's real-time threads all sleep between cycles.
  echo -1 > /proc/sys/kernel/sched_rt_runtime_us || echo "guest: real-time throttling stays on"
  for i in $ifaces; do
    ip link add dev "\$i" type vcan && ip link set "\$i" up || echo "guest: cannot create \$i"
  done
} > "$work/setup.log" 2>&1
set -a
source "$work/env.sh"
set +a
cd $(printf '%q' "$PWD") || { echo 125 > "$work/rc"; finish; }
timeout -k 5 $inner_timeout bash -c "\$(cat "$work/cmd.sh")" > "$work/output" 2>&1 < /dev/null
echo \$? > "$work/rc"
finish
INIT
chmod +x "$work/init.sh"

# The guest is the simulated robot PC: its boards, simulator and daemon share one emulated CPU,
# and a host busy with other work (a compiler, another test) stalls all of them at once for
# tens of milliseconds, which the daemon rightly takes for silent boards. On the robot the
# boards are hardware of their own and the loop runs SCHED_FIFO; here the guest gets the host's
# lowest real-time priority (round-robin 1) when we may give it, so that ordinary host load
# waits for it instead. Its idle loop sleeps in the host, so it takes a core only while busy,
# and the host's real-time throttling leaves the rest 5 % of every second.
# CUBREACH_UML_REALTIME=0 runs it as an ordinary process.
#
# Priority alone did not shield it: the guest is several host processes (its kernel and one per
# guest address space) that hand the emulated CPU to one another through ptrace, and a hand-over
# to a host CPU that runs another task costs a cross-CPU wake-up. Beside two busy loops a
# ping-pong of two SCHED_RR processes took 58 µs a round trip instead of 20 µs, and the guest
# ran ~3× slower (44 babbling poses in 166 s instead of 100 in 50 s, with silent-board faults).
# Pinned to one host CPU the same ping-pong took 16 µs with or without the busy loops: the
# guest has one emulated CPU, so it is pinned to one host CPU (the last;
# CUBREACH_UML_CPU=N picks another, CUBREACH_UML_CPU= none), and the busy loops go to the others.
rt_prefix=()
if [[ "${CUBREACH_UML_REALTIME:-1}" == 1 ]] && command -v chrt >/dev/null &&
    chrt --rr 1 true 2>/dev/null; then
  rt_prefix=(chrt --rr 1)
fi
uml_cpu=${CUBREACH_UML_CPU-$(($(nproc) - 1))}
if [[ -n "$uml_cpu" ]] && command -v taskset >/dev/null && taskset -c "$uml_cpu" true 2>/dev/null; then
  rt_prefix=(taskset -c "$uml_cpu" "${rt_prefix[@]}")
fi

start=$(date +%s.%N)
# 1 GiB: cubreachd locks its memory (mlockall), and with OpenCV's videoio (the `opencv` camera
# backend) that is ~280 MB of shared libraries; in 384 MB beside the simulator it never started.
timeout -k 5 "$timeout_s" "${rt_prefix[@]}" "$uml" mem=1024M root=/dev/root rootfstype=hostfs rootflags=/ rw \
  "uml_dir=$work" umid=guest init="$work/init.sh" con=null con0=fd:0,fd:1 \
  < /dev/null > "$work/boot.log" 2>&1
uml_status=$?

[[ -f "$work/output" ]] && cat "$work/output"
if [[ -f "$work/rc" ]]; then
  rc=$(cat "$work/rc")
  if grep -q '^guest:' "$work/setup.log" 2>/dev/null; then cat "$work/setup.log" >&2; fi
  [[ "$rc" =~ ^[0-9]+$ ]] || rc=125
  # Output redirected to a file is block-buffered: a crash loses what the command printed last.
  if [[ "$rc" -gt 128 ]]; then
    say "the command died of signal $((rc - 128)) inside user-mode Linux" \
        "(its last buffered output is lost; run it under gdb -batch -ex run -ex bt to see where)"
  elif [[ "$rc" -eq 124 ]]; then
    say "the command ran past its ${inner_timeout}s limit inside user-mode Linux"
  fi
  exit "$rc"
fi
if [[ $uml_status -eq 124 || $uml_status -eq 137 ]]; then
  say "timed out after ${timeout_s}s (user-mode Linux killed); last lines of its console:"
  tail -n 20 "$work/boot.log" >&2
  exit 124
fi
say "the user-mode Linux guest exited ($uml_status) without reporting a result" \
    "(after $(echo "$(date +%s.%N) - $start" | bc 2>/dev/null || echo '?')s); its console:"
tail -n 40 "$work/boot.log" >&2
[[ -f "$work/setup.log" ]] && cat "$work/setup.log" >&2
exit 125

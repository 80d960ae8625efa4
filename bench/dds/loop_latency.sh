#!/usr/bin/env bash
# bench/dds/loop_latency.sh [--duration S] [--pairs N]: issue 19's loop-latency benchmark. The
# daemon as bench/daemon runs it (build/bench/daemon_bench: cubreachd at 1 kHz on the paced sim
# backend, rendering, vision, logging, recording every cycle, `status` at 100 Hz, cyclictest
# beside it in the same seconds), alternately
#   A: dds off (bench/daemon/daemon_bench.yaml as it is), and
#   B: the same config with `dds.enabled: true`, joint_states at 100 Hz, status and ball on, on
#      loopback (lo, multicast off, peer 127.0.0.1), while an independent subscriber
#      (build/tests/ros_listener) receives joint_states throughout, and 30 Hz stereo pairs of
#      320×240 rgb8 images are published: by the daemon when its config knows an `images`
#      topic (checked with `cubreach config check`), otherwise by a separate process
#      (build/bench/dds_bench pub --type images --rate 30) to a dds_bench subscriber, and the
#      report says which.
# A B A B … on the same minutes (--pairs N pairs, default 2), --duration seconds each (default
# 30: keep runs short on a shared machine). Prints each run's loop wake-up latency p50/p99/max
# beside cyclictest's from the same run and their ratio, what the subscribers received, the load,
# and B against A (mean of the runs' p99s). Each run's full daemon_bench report is kept in its
# folder under OUT (default /tmp/cubreach-dds-loop-UTCTIME).
#
# Build: cmake --preset release && cmake --build --preset release \
#          --target daemon_bench dds_bench ros_listener cubreach
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${BUILD_DIR:-$root/build}
daemon_bench=$build/bench/daemon_bench
dds_bench=$build/bench/dds_bench
listener=$build/tests/ros_listener
cubreach=$build/bin/cubreach
duration=30
pairs=2
while [[ $# -gt 0 ]]; do
  case $1 in
    -d | --duration) duration=$2; shift 2 ;;
    --pairs) pairs=$2; shift 2 ;;
    -h | --help) sed -n '2,22p' "$0"; exit 0 ;;
    *) echo "loop_latency.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
for bin in "$daemon_bench" "$dds_bench" "$listener" "$cubreach"; do
  if [[ ! -x $bin ]]; then
    echo "loop_latency.sh: no $bin; build: cmake --build --preset release --target daemon_bench dds_bench ros_listener cubreach" >&2
    exit 2
  fi
done

out=${OUT:-/tmp/cubreach-dds-loop-$(date -u +%Y%m%d-%H%M%S)}
mkdir -p "$out"
domain=57  # a domain of its own, so that other DDS tests on this host do not join in
# The listener and the image processes take the transport from CYCLONEDDS_URI: loopback only.
export CYCLONEDDS_URI="<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><Peers><Peer address=\"127.0.0.1\"/></Peers><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>100</MaxAutoParticipantIndex></Discovery></Domain></CycloneDDS>"

pids=()
cleanup() {
  local pid
  for pid in "${pids[@]}"; do kill "$pid" 2> /dev/null || true; done
  wait 2> /dev/null || true
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# The vision thread's colour database, learnt once and copied into every run folder.
if [[ ! -s $out/colors.yaml ]]; then
  "$cubreach" demo --colours-only --out "$out" > "$out/colours.log" 2>&1
fi

config_a=$root/bench/daemon/daemon_bench.yaml
config_b=$out/daemon_bench_dds.yaml
dds_section() {  # dds_section TOPICS [EXTRA KEY LINES]
  printf '\ndds:\n  enabled: true\n  domain_id: %d\n  interface: lo\n  allow_multicast: false\n' "$domain"
  printf '  peers: [127.0.0.1]\n  topics: [%s]\n  joint_states_rate_hz: 100\n%s' "$1" "${2:-}"
}
# The daemon publishes images itself if its config has an `images` topic (another change).
images_by="a separate process (dds_bench pub --type images --rate 30; the daemon's dds.topics has no 'images')"
daemon_images=0
for extra in $'  images_rate_hz: 30\n' ''; do
  { cat "$config_a"; dds_section "joint_states, status, ball, images" "$extra"; } > "$config_b"
  if "$cubreach" config check "$config_b" > /dev/null 2>&1; then
    daemon_images=1
    images_by="the daemon (dds.topics has 'images'${extra:+, images_rate_hz 30})"
    break
  fi
done
if ((!daemon_images)); then
  { cat "$config_a"; dds_section "joint_states, status, ball"; } > "$config_b"
  "$cubreach" config check "$config_b" > "$out/config_check.txt" 2>&1 || {
    echo "loop_latency.sh: $config_b does not validate:" >&2
    cat "$out/config_check.txt" >&2
    exit 1
  }
fi

# run N MODE: one daemon_bench run into $out/runN-MODE; B with its subscribers and images.
rows=()
run() {
  local n=$1 mode=$2 dir=$out/run$1-$2 config=$config_a
  mkdir -p "$dir"
  cp "$out/colors.yaml" "$dir/"
  local side=()
  if [[ $mode == B ]]; then
    config=$config_b
    # Up before the daemon and until after it: the whole run is received.
    "$listener" --domain $domain --topic rt/joint_states --type joint_states --count 1000000000 \
      --timeout-s $((duration + 90)) > "$dir/joint_states.jsonl" 2> "$dir/listener.err" &
    side+=($!)
    "$dds_bench" sub --type images --domain $domain --duration $((duration + 60)) --wait-match 90 \
      > "$dir/images.sub" 2>&1 &
    side+=($!)
    if ((!daemon_images)); then
      "$dds_bench" pub --type images --rate 30 --domain $domain --duration $((duration + 30)) \
        --wait-match 60 > "$dir/images.pub" 2>&1 &
      side+=($!)
    fi
    pids+=("${side[@]}")
  fi
  echo "== run $n ($mode): daemon_bench --duration $duration --config $(basename "$config")" >&2
  "$daemon_bench" --out "$dir" --config "$config" --duration "$duration" > "$dir/report.txt" 2>&1 || {
    echo "loop_latency.sh: daemon_bench failed in run $n; see $dir/report.txt" >&2
    tail -5 "$dir/report.txt" >&2
    exit 1
  }
  local pid
  for pid in "${side[@]}"; do kill "$pid" 2> /dev/null || true; done
  for pid in "${side[@]}"; do wait "$pid" 2> /dev/null || true; done
  # "cubreachd loop (recording)  samples min mean p50 p90 p99 p99.9 max" and "cyclictest …"
  local ours theirs load received images
  ours=$(awk '/^cubreachd loop \(recording\)/ {print $7, $9, $11}' "$dir/report.txt")
  theirs=$(awk '/^cyclictest / {print $4, $6, $8}' "$dir/report.txt")
  load=$(sed -n 's/.*load average over the run: min \([0-9.]*\), mean \([0-9.]*\), max \([0-9.]*\).*busy.*/\2/p' "$dir/report.txt")
  received=-
  images=-
  if [[ $mode == B ]]; then
    received=$(wc -l < "$dir/joint_states.jsonl")
    images=$(sed -n 's/.*summary: received \([0-9]*\).*/\1/p' "$dir/images.sub")
    images=${images:-0}
  fi
  # shellcheck disable=SC2086  # three numbers each
  rows+=("$(printf "%-4s %-4s %s %s %s %s %s" "$n" "$mode" "$ours" "$theirs" "$load" "$received" "$images")")
}

started=$(date -u '+%Y-%m-%d %H:%M:%S')
n=0
for ((p = 0; p < pairs; ++p)); do
  run $((++n)) A
  run $((++n)) B
done

echo
echo "loop_latency.sh: started $started UTC, $((2 * pairs)) runs of $duration s (A B A B …), folder $out"
echo "A: $config_a (dds off)"
echo "B: $config_b (dds on: joint_states 100 Hz, status, ball; domain $domain on lo, multicast off)"
echo "   joint_states received throughout by build/tests/ros_listener (its own IDL, CYCLONEDDS_URI on lo)"
echo "   30 Hz stereo 320×240 rgb8 image pairs published by $images_by,"
echo "   received by dds_bench sub --type images"
echo "loop thread: $(sed -n 's/.*loop thread cubreachd-rt: \(.*\)$/\1/p' "$out/run1-A/report.txt")"
echo
printf "%-4s %-4s %8s %8s %8s   %8s %8s %8s   %6s %6s %6s   %5s %10s %8s\n" run mode "loop p50" p99 max \
  "cyc p50" p99 max "r p50" "r p99" "r max" load "js recv" "images"
for r in "${rows[@]}"; do
  # shellcheck disable=SC2086
  set -- $r
  awk -v n="$1" -v m="$2" -v a="$3" -v b="$4" -v c="$5" -v x="$6" -v y="$7" -v z="$8" -v l="$9" \
    -v js="${10}" -v im="${11}" 'function r(p, q) { return q > 0 ? p / q : 0 }
    BEGIN { printf "%-4s %-4s %8.0f %8.0f %8.0f   %8.0f %8.0f %8.0f   %6.2f %6.2f %6.2f   %5.2f %10s %8s\n",
      n, m, a, b, c, x, y, z, r(a, x), r(b, y), r(c, z), l, js, im }'
done
echo "(wake-up latency [µs]: the loop's from the recording, cyclictest's measured beside it in the"
echo " same run; r = loop / cyclictest; load = mean 1-min load average over the run; js recv ="
echo " joint_states the listener received (100 Hz × the daemon's life); images = left + right received)"
printf '%s\n' "${rows[@]}" | awk '{ s[$2] += $4; c[$2] += $7; k[$2]++; mx[$2] = ($5 > mx[$2] ? $5 : mx[$2]) }
  END { if (k["A"] && k["B"]) printf "\nmean p99: A %.1f µs (cyclictest %.1f), B %.1f µs (cyclictest %.1f); B/A %.2f; highest max: A %.0f, B %.0f µs\n",
    s["A"] / k["A"], c["A"] / k["A"], s["B"] / k["B"], c["B"] / k["B"], (s["A"] > 0 ? s["B"] / s["A"] : 0), mx["A"], mx["B"] }'

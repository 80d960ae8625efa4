#!/usr/bin/env bash
# bench/dds/netns.sh [--duration S] [--joints N]: issue 19's network benchmark. Throughput and
# latency of joint_states and of 320×240 rgb8 stereo image pairs between two network namespaces,
# our code path (build/bench/dds_bench: dds::Participant / dds::Endpoint writers of the generated
# ROS types, the daemon's QoS) beside Cyclone's own ddsperf on the same path and the same Cyclone
# configuration (dds_bench xml: the veth interface, multicast off, the peer's address).
#
# It makes namespaces cbdds-a-PID and cbdds-b-PID joined by a veth pair (10.77.0.1/24 in a,
# 10.77.0.2/24 in b), publishes in a and subscribes in b, and deletes both namespaces on exit,
# also on failure or Ctrl-C. No packet leaves them. Where `ip netns` cannot be used (no root,
# a container without CAP_SYS_ADMIN), it says so and runs the same on loopback instead.
#
# Prints, per case (joint_states as the daemon writes them and with Cyclone's write batching,
# which ddsperf always has on; images with the ROS image QoS, best-effort keep-last 1; images
# reliable): messages/s and MB/s received (the steady seconds: each run's first and last whole
# second left out) by ours and by ddsperf, the ratio (goal: ours >= 0.8 × ddsperf), our losses
# and one-way latency under that load (receive time minus the header's stamp: one host clock);
# then round trips at 100 Hz, ours (dds_bench ping/pong, timed and answered in the readers'
# listeners as ddsperf does) beside ddsperf ping/pong (which prints half round trips: doubled).
# Each case runs --duration seconds (default 10) per tool: keep it short on a shared machine.
#
# Build: cmake --preset release && cmake --build --preset release --target dds_bench
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bench=${DDS_BENCH:-$root/build/bench/dds_bench}
duration=10
joints=16
while [[ $# -gt 0 ]]; do
  case $1 in
    -d | --duration) duration=$2; shift 2 ;;
    --joints) joints=$2; shift 2 ;;
    -h | --help) sed -n '2,25p' "$0"; exit 0 ;;
    *) echo "netns.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
if [[ ! -x $bench ]]; then
  echo "netns.sh: no $bench; build it: cmake --build --preset release --target dds_bench" >&2
  exit 2
fi
command -v ddsperf > /dev/null || { echo "netns.sh: no ddsperf (apt install cyclonedds-tools)" >&2; exit 2; }

ns_a=cbdds-a-$$
ns_b=cbdds-b-$$
veth_a=cbva$$
veth_b=cbvb$$
out=$(mktemp -d /tmp/cubreach-dds-netns-XXXXXX)
pids=()
use_netns=0

cleanup() {
  local pid
  for pid in "${pids[@]}"; do kill "$pid" 2> /dev/null || true; done
  wait 2> /dev/null || true
  if ((use_netns)); then
    ip netns del "$ns_a" 2> /dev/null || true  # takes its end of the veth pair with it
    ip netns del "$ns_b" 2> /dev/null || true
  fi
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# Namespaces: a veth pair with one end in each, nothing else in them but loopback.
if ip netns add "$ns_a" 2> "$out/netns.err"; then
  use_netns=1
  ip netns add "$ns_b"
  ip link add "$veth_a" type veth peer name "$veth_b"
  ip link set "$veth_a" netns "$ns_a"
  ip link set "$veth_b" netns "$ns_b"
  ip -n "$ns_a" addr add 10.77.0.1/24 dev "$veth_a"
  ip -n "$ns_b" addr add 10.77.0.2/24 dev "$veth_b"
  for ns in "$ns_a" "$ns_b"; do ip -n "$ns" link set lo up; done
  ip -n "$ns_a" link set "$veth_a" up
  ip -n "$ns_b" link set "$veth_b" up
  in_a=(ip netns exec "$ns_a")
  in_b=(ip netns exec "$ns_b")
  if_a=$veth_a peer_a=10.77.0.2
  if_b=$veth_b peer_b=10.77.0.1
  path="network namespaces $ns_a ($veth_a 10.77.0.1) -> $ns_b ($veth_b 10.77.0.2), veth MTU $(ip -n "$ns_a" -o link show "$veth_a" | sed -n 's/.* mtu \([0-9]*\).*/\1/p')"
else
  echo "NOTE: ip netns is not available here ($(head -1 "$out/netns.err")): loopback instead" >&2
  in_a=(env)
  in_b=(env)
  if_a=lo peer_a=127.0.0.1
  if_b=lo peer_b=127.0.0.1
  path="loopback (no network namespaces)"
fi

domain=40
# ddsperf's per-second "sub" lines: "... size S total T lost L delta D lost l rate R kS/s ...";
# the mean rate over the seconds but the first and the last (as dds_bench sub counts).
ddsperf_rate() {
  grep -o 'rate [0-9.]* kS/s' "$1" | awk '{r[NR] = $2 * 1000} END {
    if (NR >= 3) { s = 0; for (i = 2; i < NR; ++i) s += r[i]; printf "%.1f", s / (NR - 2) }
    else if (NR > 0) { s = 0; for (i = 1; i <= NR; ++i) s += r[i]; printf "%.1f", s / NR }
    else printf "0" }'
}
ddsperf_lost() {
  grep -o 'total [0-9]* lost [0-9]*' "$1" | tail -1 | awk '{print $4}'
}
field() {  # field NAME FILE: the value after NAME on the "summary:" line
  sed -n "s/.*summary:.* $1 \([0-9.]*\).*/\1/p" "$2" | tail -1
}

# run_case NAME TYPE QOS DDSPERF_QOS_FLAGS [OUR_PUB_FLAGS]
results=()
run_case() {
  local name=$1 type=$2 qos=$3 flags=$4 pub_flags=${5:-}
  local common=(--type "$type" --qos "$qos" --joints "$joints")
  local size
  size=$("$bench" size "${common[@]}")
  ((++domain))
  echo "== $name: ours (dds_bench pub/sub, $qos), payload $size bytes, $duration s" >&2
  "${in_b[@]}" "$bench" sub "${common[@]}" --domain $domain --interface "$if_b" --peer "$peer_b" \
    --duration "$duration" > "$out/$name.ours.sub" 2>&1 &
  local sub=$!
  pids+=("$sub")
  # shellcheck disable=SC2086  # pub_flags are words
  "${in_a[@]}" "$bench" pub "${common[@]}" $pub_flags --domain $domain --interface "$if_a" --peer "$peer_a" \
    --duration $((duration + 3)) > "$out/$name.ours.pub" 2>&1 || true
  wait "$sub" || true
  ((++domain))
  echo "== $name: ddsperf pub/sub $flags size $size, $duration s" >&2
  local uri_a uri_b
  uri_a=$("$bench" xml --domain $domain --interface "$if_a" --peer "$peer_a")
  uri_b=$("$bench" xml --domain $domain --interface "$if_b" --peer "$peer_b")
  # shellcheck disable=SC2086  # flags are words
  "${in_b[@]}" env CYCLONEDDS_URI="$uri_b" ddsperf -D $((duration + 2)) -i $domain $flags sub \
    > "$out/$name.ddsperf.sub" 2>&1 &
  sub=$!
  pids+=("$sub")
  sleep 1
  # shellcheck disable=SC2086
  "${in_a[@]}" env CYCLONEDDS_URI="$uri_a" ddsperf -D "$duration" -i $domain $flags pub size "$size" \
    > "$out/$name.ddsperf.pub" 2>&1 || true
  wait "$sub" || true
  local ours theirs
  ours=$(field messages_per_s "$out/$name.ours.sub")
  theirs=$(ddsperf_rate "$out/$name.ddsperf.sub")
  results+=("$(awk -v n="$name" -v s="$size" -v o="${ours:-0}" -v t="${theirs:-0}" \
    -v lo="$(field lost "$out/$name.ours.sub")" -v lt="$(ddsperf_lost "$out/$name.ddsperf.sub")" \
    -v p50="$(field latency_us_p50 "$out/$name.ours.sub")" \
    -v p99="$(field p99 "$out/$name.ours.sub")" -v mx="$(field max "$out/$name.ours.sub")" \
    'BEGIN { printf "%-22s %8d %11.0f %8.2f %11.0f %8.2f %6.2f %9s %9s %8.0f %8.0f %8.0f",
      n, s, o, o * s / 1e6, t, t * s / 1e6, (t > 0 ? o / t : 0), lo, lt, p50, p99, mx }')")
}

# run_pingpong NAME TYPE
pings=()
run_pingpong() {
  local name=$1 type=$2
  local common=(--type "$type" --qos reliable --joints "$joints")
  local size
  size=$("$bench" size "${common[@]}")
  ((++domain))
  echo "== $name: round trips at 100 Hz, ours then ddsperf, $duration s each" >&2
  "${in_b[@]}" "$bench" pong "${common[@]}" --domain $domain --interface "$if_b" --peer "$peer_b" \
    --duration $((duration + 5)) > "$out/$name.ours.pong" 2>&1 &
  local pong=$!
  pids+=("$pong")
  "${in_a[@]}" "$bench" ping "${common[@]}" --domain $domain --interface "$if_a" --peer "$peer_a" \
    --rate 100 --duration "$duration" > "$out/$name.ours.ping" 2>&1 || true
  kill "$pong" 2> /dev/null || true
  wait "$pong" 2> /dev/null || true
  ((++domain))
  local uri_a uri_b
  uri_a=$("$bench" xml --domain $domain --interface "$if_a" --peer "$peer_a")
  uri_b=$("$bench" xml --domain $domain --interface "$if_b" --peer "$peer_b")
  "${in_b[@]}" env CYCLONEDDS_URI="$uri_b" ddsperf -D $((duration + 3)) -i $domain pong \
    > "$out/$name.ddsperf.pong" 2>&1 &
  pong=$!
  pids+=("$pong")
  sleep 1
  "${in_a[@]}" env CYCLONEDDS_URI="$uri_a" ddsperf -D "$duration" -i $domain ping 100Hz size "$size" \
    > "$out/$name.ddsperf.ping" 2>&1 || true
  wait "$pong" 2> /dev/null || true
  # ddsperf prints a distribution per second of HALF the round trip (ddsperf.c, process_pong:
  # (tnow - source_timestamp) / 2): doubled here; the median of its p50s, the highest p99 and max.
  local theirs lines p50
  lines=$(grep -o '50% [0-9.]*us 90% [0-9.]*us 99% [0-9.]*us max [0-9.]*us cnt [0-9]*' \
    "$out/$name.ddsperf.ping" | tr -d 'us%' || true)
  if [[ -z $lines ]]; then
    theirs="0 0 0 0"
  else
    p50=$(awk '{print $2}' <<< "$lines" | sort -g | awk '{v[NR] = $1} END {print v[int((NR + 1) / 2)]}')
    theirs=$(awk -v p50="$p50" '{if ($6 > p99) p99 = $6; if ($8 > mx) mx = $8; n += $10}
      END {printf "%d %.0f %.0f %.0f", n, 2 * p50, 2 * p99, 2 * mx}' <<< "$lines")
  fi
  # shellcheck disable=SC2086  # $theirs is four numbers
  pings+=("$(printf "%-22s %8d   ours %6s rt  %8.0f %8.0f %8.0f   ddsperf %6s rt  %8.0f %8.0f %8.0f" \
    "$name" "$size" "$(field round_trips "$out/$name.ours.ping")" \
    "$(field p50 "$out/$name.ours.ping")" "$(field p99 "$out/$name.ours.ping")" \
    "$(field max "$out/$name.ours.ping")" $theirs)")
}

started=$(date -u '+%Y-%m-%d %H:%M:%S')
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
run_case joint_states joint_states auto "-k 10"
run_case joint_states_batched joint_states auto "-k 10" --batch
run_case images_best_effort images auto "-u -k 1"
run_case images_reliable images reliable "-k 10"
run_pingpong joint_states joint_states
run_pingpong image images

echo
echo "netns.sh: started $started UTC, $duration s per run, on $path"
echo "Cyclone configuration (both tools): $("$bench" xml --domain 0 --interface "$if_a" --peer "$peer_a")"
echo "load average before: $load_before, after: $(cut -d' ' -f1-3 /proc/loadavg) ($(nproc) CPUs)"
echo "QoS: joint_states reliable keep-last 10 (ROS 2 default; ddsperf -k 10), images best-effort"
echo "     keep-last 1 (dds::kImageQos; ddsperf -u -k 1) and reliable keep-last 10; as fast as each goes"
echo "batching: ddsperf turns Cyclone's write batching on (dds_write_set_batch, process-wide) and flushes"
echo "     only pings; the daemon does not batch. joint_states is ours as the daemon writes (one RTPS"
echo "     message per sample); joint_states_batched is our path with dds_bench pub --batch."
echo "images: one message per left or right image (a stereo pair is two); joint_states: $joints joints"
echo
printf "%-22s %8s %11s %8s %11s %8s %6s %9s %9s %8s %8s %8s\n" "throughput" "bytes" "ours msg/s" \
  "MB/s" "ddsperf/s" "MB/s" "ratio" "ours lost" "dp lost" "1way p50" "p99" "max"
for r in "${results[@]}"; do echo "$r"; done
echo "(MB/s = messages/s × payload bytes; one-way latency [µs] of ours under that load: receive minus stamp)"
echo
printf "%-22s %8s   %-35s   %s\n" "round trip at 100 Hz" "bytes" "ours: count, p50 p99 max [µs]" \
  "ddsperf: count, median 1-s p50, highest 1-s p99, max [µs] (its half round trips × 2)"
for r in "${pings[@]}"; do echo "$r"; done
echo
echo "raw outputs: $out"

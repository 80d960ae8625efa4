#!/usr/bin/env bash
# Builds the libFuzzer harnesses (preset `fuzz`, clang) and runs each for SECONDS (default 30)
# from its seed corpus fuzz/corpus/<name>/. Fails when a harness finds a crash, a hang or a
# sanitizer report; the reproducer is left in build-fuzz/findings/<name>/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-30}

cmake --preset fuzz >/dev/null
cmake --build --preset fuzz --target fuzzers -j "$(nproc)"

status=0
for harness in build-fuzz/fuzz/*_fuzz; do
  name=$(basename "$harness" _fuzz)
  corpus=build-fuzz/corpus/$name
  findings=build-fuzz/findings/$name
  rm -rf "$corpus" "$findings"
  mkdir -p "$corpus" "$findings"
  [[ -d fuzz/corpus/$name ]] && cp -r fuzz/corpus/"$name"/. "$corpus"/
  dict=()
  [[ -f fuzz/$name.dict ]] && dict=(-dict="fuzz/$name.dict")
  echo "fuzz: $name for ${seconds}s"
  if ! "$harness" "$corpus" "${dict[@]}" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
      -artifact_prefix="$findings/" -print_final_stats=1 >"$findings/log.txt" 2>&1; then
    echo "fuzz: $name FAILED; see $findings/log.txt" >&2
    tail -40 "$findings/log.txt" >&2
    status=1
  else
    grep -E "stat::number_of_executed_units|cov:" "$findings/log.txt" | tail -2 | sed "s/^/fuzz: $name: /"
  fi
done
exit $status

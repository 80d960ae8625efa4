#!/usr/bin/env bash
# Builds the libFuzzer harnesses (preset `fuzz`, clang) and runs each for SECONDS (default 30)
# from its seed corpus fuzz/corpus/<name>/. Fails when a harness finds a crash, a hang or a
# sanitizer report; the reproducer is left in build-fuzz/findings/<name>/.
#
# FUZZ_SEED=N makes the mutations repeatable: a run explores the same inputs in the same order,
# a slower machine only fewer of them. scripts/test.sh (CI) passes a fixed seed so that its
# verdict is the code's, not the luck of the draw; without it each run explores afresh, which is
# how to look for new bugs (then add the reproducer to fuzz/corpus/<name>/ with the fix).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-30}
seed=()
[[ -n "${FUZZ_SEED:-}" ]] && seed=(-seed="$FUZZ_SEED")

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
  if ! "$harness" "$corpus" "${dict[@]}" "${seed[@]}" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
      -artifact_prefix="$findings/" -print_final_stats=1 >"$findings/log.txt" 2>&1; then
    echo "fuzz: $name FAILED; see $findings/log.txt" >&2
    tail -40 "$findings/log.txt" >&2
    status=1
  else
    grep -E "stat::number_of_executed_units|cov:" "$findings/log.txt" | tail -2 | sed "s/^/fuzz: $name: /"
  fi
done
exit $status

#!/usr/bin/env bash
# `cubreach config check`: accepts every shipped daemon config, and for a bad file exits 2 with
# the file, line, column and key in the message.
set -euo pipefail
cubreach=$1
source_dir=$2
# From the repository: the shipped configs' relative paths (scenarios) are relative to the
# folder the daemon is started from, which they say is the repository's.
for f in "$source_dir"/config/*.yaml; do
  (cd "$source_dir" && "$cubreach" config check "config/${f##*/}" >/dev/null)
done
bad=$(mktemp /tmp/cubreach-bad.XXXXXX.yaml)
trap 'rm -f "$bad"' EXIT
printf 'loop:\n  period_s: 0.001\nrealtime:\n  priority: 120\n' >"$bad"
set +e
out=$("$cubreach" config check "$bad" 2>&1)
status=$?
set -e
[[ $status -eq 2 ]] || { echo "expected exit 2, got $status: $out"; exit 1; }
[[ $out == *"$bad:4:13: realtime.priority: expected a value in [0, 99], got 120"* ]] || { echo "unexpected: $out"; exit 1; }
# Not piped into grep -q: grep would stop reading at the match, and the SIGPIPE of a long
# listing would fail the test under pipefail.
defaults=$("$cubreach" config defaults)
grep -q "overrun_policy: skip_missed" <<< "$defaults"
# The hint of `robot.options` and `cameras.options` names `config defaults --backend NAME`,
# and that command documents the backend's options.
grep -q "config defaults --backend NAME" <<< "$defaults"
sim_defaults=$("$cubreach" config defaults --backend sim)
grep -q "^scenario:" <<< "$sim_defaults" || { echo "no scenario in: $sim_defaults"; exit 1; }
set +e
out=$("$cubreach" config defaults --backend nosuch 2>&1)
status=$?
set -e
[[ $status -ne 0 && $out == *"unknown backend 'nosuch'; known: "* ]] || { echo "unexpected: $status $out"; exit 1; }

#!/usr/bin/env bash
# Runs a test at SCHED_RR priority 1 when this user may (root in CI), as the daemon's loop runs
# on the robot: the test then measures the code, not the other processes of a busy machine
# (scripts/stress-tests.sh runs two busy loops beside it). Where the priority is refused the test
# runs as it is, and says so. CUBREACH_TEST_REALTIME=0 runs it at normal priority.
set -euo pipefail
if [[ "${CUBREACH_TEST_REALTIME:-1}" == 1 ]] && command -v chrt >/dev/null &&
    chrt --rr 1 true 2>/dev/null; then
  exec chrt --rr 1 "$@"
fi
echo "run-realtime: at normal priority (SCHED_RR refused or CUBREACH_TEST_REALTIME=0)" >&2
exec "$@"

#!/usr/bin/env bash
# Installs what is missing, builds cubreach, and runs the main job: `cubreach demo` (the
# simulated robot babbles, learns its forward model, finds the ball and reaches it, and writes
# a report). Extra arguments go to `cubreach demo` (e.g. --quick, --targets 5, --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target cubreach
exec build/bin/cubreach demo "$@"

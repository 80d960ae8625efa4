#!/usr/bin/env bash
# ros2.mcap_node_check: an MCAP file of every message type, written by our writer
# (write_mcap_sample), read by tools we did not write (tests/ros2/node/check_mcap.cjs:
# @mcap/core, @foxglove/rosmsg, @foxglove/rosmsg2-serialization, installed by
# scripts/install-node-deps.sh into a cache; the first run needs the npm registry).
#
#   node_check.sh WRITE_MCAP_SAMPLE SOURCE_DIR
set -euo pipefail

tool=$1
src=$2
if ! modules=$("$src/scripts/install-node-deps.sh"); then
  echo "node_check: the node packages could not be installed (see above)" >&2
  exit 1
fi
dir=$(mktemp -d "${TMPDIR:-/tmp}/cubreach-mcap-node.XXXXXX")
"$tool" "$dir/sample.mcap" "$dir/expected.json"
if ! NODE_PATH=$modules node "$src/tests/ros2/node/check_mcap.cjs" "$dir/sample.mcap" \
    "$dir/expected.json"; then
  echo "node_check: the files are kept in $dir" >&2
  exit 1
fi
rm -rf "$dir"

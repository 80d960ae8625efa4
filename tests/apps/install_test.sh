#!/usr/bin/env bash
# Installs the build into a temporary prefix and builds a separate project against it with
# find_package(cubreach): the exported package must be complete and relocatable.
set -euo pipefail
build_dir=$1
source_dir=$2
work=$(mktemp -d /tmp/cubreach-install-test.XXXXXX)
trap 'rm -rf "$work"' EXIT
cmake --install "$build_dir" --prefix "$work/prefix" >/dev/null
test -x "$work/prefix/bin/cubreach"
test -x "$work/prefix/bin/cubreachd"
test -f "$work/prefix/lib/cmake/cubreach/cubreachConfig.cmake"
# The systemd unit, its paths those of this prefix (docs/daemon.md, "systemd").
unit="$work/prefix/lib/systemd/system/cubreachd.service"
grep -qx "Type=notify" "$unit"
grep -qx "ExecStart=$work/prefix/bin/cubreachd --config $work/prefix/etc/cubreach/cubreachd.yaml" "$unit"
grep -qx 'ExecReload=/bin/kill -HUP $MAINPID' "$unit"
grep -qx "RuntimeDirectory=cubreach" "$unit"
if grep -q "@" "$unit"; then echo "unfilled placeholder in $unit" >&2; exit 1; fi
test -f "$work/prefix/share/cubreach/config/fake.yaml"
cmake -S "$source_dir/tests/apps/consumer" -B "$work/consumer" -G Ninja \
  -DCMAKE_PREFIX_PATH="$work/prefix" >/dev/null
cmake --build "$work/consumer" >/dev/null
LD_LIBRARY_PATH="$work/prefix/lib" "$work/consumer/consumer"
"$work/prefix/bin/cubreach" --help >/dev/null

#!/usr/bin/env bash
# Installs the node packages of tests/ros2/node (package.json, versions pinned by its
# package-lock.json) into a cache folder keyed on both files' hash, and prints the folder's
# node_modules path. Idempotent: an installed key returns at once, without the network.
#
#   scripts/install-node-deps.sh            # prints e.g. ~/.cache/cubreach/node/3f2a…/node_modules
#
# The cache is ${XDG_CACHE_HOME:-$HOME/.cache}/cubreach/node/<hash>; a folder is renamed into
# place only once `npm ci` has succeeded, so an interrupted install is never taken for a
# finished one. Needs node and npm (Debian: nodejs, npm) and access to the npm registry.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
spec=$here/tests/ros2/node
cache=${XDG_CACHE_HOME:-$HOME/.cache}/cubreach/node
key=$(cat "$spec/package.json" "$spec/package-lock.json" | sha256sum | cut -c1-16)
target=$cache/$key

if [[ -f $target/.installed ]]; then
  echo "$target/node_modules"
  exit 0
fi

for tool in node npm; do
  if ! command -v "$tool" >/dev/null; then
    echo "install-node-deps: '$tool' not found; install node and npm (Debian: apt-get install nodejs npm)" >&2
    exit 1
  fi
done

mkdir -p "$cache"
work=$(mktemp -d "$cache/.install-$key.XXXXXX")
trap 'rm -rf "$work"' EXIT
cp "$spec/package.json" "$spec/package-lock.json" "$work/"
if ! (cd "$work" && npm ci --no-audit --no-fund --loglevel=error >&2); then
  echo "install-node-deps: 'npm ci' failed in $work (is the npm registry reachable? npm config get registry: $(npm config get registry 2>/dev/null))" >&2
  exit 1
fi
touch "$work/.installed"
# A folder left without its mark (by hand) is replaced.
if [[ -d $target && ! -f $target/.installed ]]; then rm -rf "$target"; fi
# Another run may have finished first: keep its folder.
if ! mv -T "$work" "$target" 2>/dev/null; then
  [[ -f $target/.installed ]] || { echo "install-node-deps: cannot move $work to $target" >&2; exit 1; }
fi
trap - EXIT
rm -rf "$work"
echo "$target/node_modules"

#!/usr/bin/env bash
# Installs the Debian 12 packages cubreach needs to build, test and run, if any are missing.
# Idempotent; runs apt-get as root, or through sudo otherwise.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build ccache pkg-config git clang clang-format libclang-rt-14-dev
  # libraries
  libeigen3-dev libopencv-dev libode-dev libspdlog-dev libfmt-dev libyaml-cpp-dev
  nlohmann-json3-dev libcli11-dev libsystemd-dev libreaderwriterqueue-dev zlib1g-dev
  libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri
  # ROS 2 over DDS: Cyclone DDS's C library and its IDL compiler (idlc), ddsperf for the benchmark
  cyclonedds-dev cyclonedds-tools
  # tests, benchmarks, reports
  libgtest-dev libgmock-dev libbenchmark-dev libfuzzylite-dev rt-tests gnuplot-nox nodejs
  # CAN: can-utils, and a user-mode Linux kernel with vcan for hosts whose kernel has no CAN
  can-utils user-mode-linux kmod iproute2
)
# npm installs the node packages of the MCAP checks (scripts/install-node-deps.sh). Debian ships
# it as a package of its own; a nodejs that bundles npm (NodeSource's) conflicts with that one.
command -v npm >/dev/null || packages+=(npm)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

sudo=()
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  sudo=(sudo)
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -qq
"${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"

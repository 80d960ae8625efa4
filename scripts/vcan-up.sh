#!/usr/bin/env bash
# Brings up virtual CAN interfaces on a host whose kernel has vcan (a robot PC, a developer
# laptop): loads the modules and creates and raises each interface (default: vcan0 vcan1).
#
#   sudo scripts/vcan-up.sh [IFACE...]         create and bring up
#   sudo scripts/vcan-up.sh --down [IFACE...]  delete them again
#
# `cubreach sim --can vcan0` / `cubreach can serve-boards --iface vcan0` then serve virtual
# iCub boards there, and the `can` backend talks to them as to the real ones. On a kernel built
# without CAN (`ip link add ... type vcan` says "Unknown device type"), use
# tests/vcan/run-in-uml.sh instead, which boots a user-mode Linux kernel that has it.
set -eu
down=0
if [[ "${1:-}" == "--down" ]]; then down=1; shift; fi
ifaces=("$@")
[[ ${#ifaces[@]} -gt 0 ]] || ifaces=(vcan0 vcan1)

if [[ "$(id -u)" != 0 ]]; then
  echo "vcan-up.sh: creating network interfaces needs root (try: sudo $0 $*)" >&2
  exit 1
fi
if [[ $down -eq 1 ]]; then
  for i in "${ifaces[@]}"; do ip link del dev "$i" 2>/dev/null && echo "$i: deleted" || true; done
  exit 0
fi
if ! modprobe vcan 2>/dev/null || ! modprobe can_raw 2>/dev/null; then
  echo "vcan-up.sh: this kernel has no vcan/can_raw modules (CONFIG_CAN_VCAN, CONFIG_CAN_RAW)." >&2
  echo "  On Debian/Ubuntu install linux-modules-extra-\$(uname -r); on a kernel without CAN" >&2
  echo "  run the CAN tests through tests/vcan/run-in-uml.sh (user-mode Linux)." >&2
  exit 1
fi
modprobe sch_plug 2>/dev/null || true  # used by the tests that fill the TX queue
for i in "${ifaces[@]}"; do
  if ! ip link show dev "$i" >/dev/null 2>&1; then
    ip link add dev "$i" type vcan
  fi
  # A longer TX queue than the default 10 frames, as recommended for bursts of set-points.
  ip link set "$i" txqueuelen 1000
  ip link set "$i" up
  echo "$i: up ($(ip -br link show dev "$i" | awk '{print $2}'))"
done

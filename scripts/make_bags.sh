#!/usr/bin/env bash
# Regenerates the bundled recorded runs in bags/: for each shape, the real node runs inside a
# private network namespace (loopback only) while scripts/scripted_perception.py plays a
# scripted exit-ramp perception stream to it over Cyclone DDS; the node's own run log is the
# bag. Needs the release binary and .venv (scripts/test.sh makes both).
#   usage: scripts/make_bags.sh [SHAPE...]   (default: trapezoid half_sine rectangular)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
bin="${SPEED_ADVISOR_BIN:-$root/target/release/speed-advisor}"
py="$root/.venv/bin/python"
[ -x "$bin" ] || { echo "build first: $bin is missing (cargo build --release)"; exit 1; }
[ -x "$py" ] || { echo ".venv is missing (scripts/test.sh creates it)"; exit 1; }
shapes=("$@")
[ ${#shapes[@]} -gt 0 ] || shapes=(trapezoid half_sine rectangular)
mkdir -p bags
for shape in "${shapes[@]}"; do
  work=$(mktemp -d)
  out="bags/exit_ramp_${shape}.mcap"
  echo "== $out"
  timeout 180 unshare -n sh -c 'ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec "$@"' netns \
    "$py" scripts/scripted_perception.py "$bin" "$shape" "$root/$out" "$work"
  rm -rf "$work"
  "$bin" bag info "$out"
done

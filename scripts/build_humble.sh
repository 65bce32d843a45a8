#!/usr/bin/env bash
# Builds the node for ROS 2 Humble (the rmw's 24-byte Gid in ros_discovery_info; Cargo.toml,
# [features]) as target/release/speed-advisor-humble, for tests/dds/test_graph.py. Cargo keeps
# both variants' artifacts, so the default build run last only puts the default binary back
# (no compilation) and target/release/speed-advisor stays the default (Jazzy) node.
#   usage: scripts/build_humble.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked --no-default-features --features humble --bin speed-advisor
cp target/release/speed-advisor target/release/speed-advisor-humble
cargo build --release --locked --bin speed-advisor
cmp -s target/release/speed-advisor target/release/speed-advisor-humble &&
  { echo "error: the Humble and default builds are the same binary" >&2; exit 1; }
echo "built target/release/speed-advisor-humble"

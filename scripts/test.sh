#!/usr/bin/env bash
# The whole test suite, from a fresh machine: installs what the tests need (system packages
# with apt-get where missing, Python packages in a virtual environment it creates), builds,
# runs the Rust tests and the Python interop checks.
#   usage: scripts/test.sh
# Installing a missing system package needs root (apt-get; CI runs this script as root). Run as
# another user it installs nothing: it stops with the list of missing packages instead.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

say() { printf '\n== %s\n' "$*"; }

say "system packages"
need=()
command -v pkg-config >/dev/null || need+=(pkg-config)
pkg-config --exists fontconfig 2>/dev/null || need+=(libfontconfig1-dev)
pkg-config --exists freetype2 2>/dev/null || need+=(libfreetype-dev)
command -v ip >/dev/null || need+=(iproute2)
command -v unshare >/dev/null || need+=(util-linux)
python3 -c 'import venv, ensurepip' 2>/dev/null || need+=(python3-venv)
# The ROS 2 build toolchain for tests/ros2/ and Fast DDS for tests/dds/ (Debian 12 packages).
for pkg in cmake g++ ament-cmake rosidl-core python3-rosidl rosidl-generator-c-cpp rosidl-tools \
    librosidl-runtime-c-cpp-dev librosidl-typesupport-introspection-c-cpp-dev colcon \
    python3-colcon-core python3-colcon-cmake python3-colcon-ros python3-ament-index \
    libfastrtps-dev libfastcdr-dev; do
  [ "$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null)" = "install ok installed" ] || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "error: missing system packages: ${need[*]}" >&2
    echo "installing them needs root (apt-get): run scripts/test.sh as root, or first" >&2
    echo "  sudo apt-get install ${need[*]}" >&2
    exit 1
  fi
  echo "installing: ${need[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq && apt-get install -y -qq "${need[@]}" >/dev/null
else
  echo "all present"
fi

say "python environment (.venv)"
venv="$root/.venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check -r tests/requirements.txt

say "build"
cargo build --release --locked --all-targets
# The node for ROS 2 Humble too (tests/dds/test_graph.py).
scripts/build_humble.sh

say "rust tests"
cargo test --release --locked

say "python checks"
export SPEED_ADVISOR_BIN="$root/target/release/speed-advisor"
export SPEED_ADVISOR_HUMBLE_BIN="$root/target/release/speed-advisor-humble"
set +e
"$venv/bin/python" -m pytest -q -p no:cacheprovider tests "$@"
rc=$?
set -e
# pytest exits 5 when it collects no test: that is a failure of the suite here.
if [ $rc -ne 0 ]; then
  echo "python checks failed (pytest exit $rc)"
  exit $rc
fi
echo "all tests passed"

#!/usr/bin/env bash
# Builds the repository's two ROS 2 packages with the real ROS 2 toolchain (Debian 12's
# ament_cmake, rosidl, colcon) as a user would, the repository linked into a workspace's src/,
# and checks what they install:
#   1. colcon finds exactly the packages speed_advisor_msgs (msg/) and speed_advisor (ament/)
#      in the repository (tests/ holds a COLCON_IGNORE), and builds the stand-ins under
#      tests/ros2/standins/ (builtin_interfaces, std_msgs, rosidl_default_generators,
#      rosidl_default_runtime: not in Debian) and speed_advisor_msgs;
#   2. the C and C++ headers of every message in msg/ exist and compile (-fsyntax-only);
#   3. `rosidl translate` parses every .msg;
#   4. the C++ consumer tests/ros2/check_msgs/ sees the members, from the C++ introspection
#      type support, as the fields of each .msg file, in order;
#   5. it fills a SpeedBump and prints it with to_yaml: the output is checked;
#   6. colcon builds speed_advisor (cargo build: nothing to compile after scripts/test.sh's
#      build), once installed by copy and once with --symlink-install: its version is the
#      crate's, the installed binary is cargo's, the ament index finds the node where
#      `ros2 run speed_advisor speed_advisor` looks, the installed launch file's defaults are
#      the installed binary and parameters, and the node started that way (in a private
#      network namespace) comes up and stops cleanly on SIGTERM; with tests configured, the
#      crate's Rust tests are registered for `colcon test`;
#   7. the ROS 2 distribution (ROS_DISTRO) picks cargo's build: Humble's feature into its own
#      target folder, Jazzy's by default, an unsupported distribution refused with the reason
#      (configure step only).
# Exits non-zero with a message on the first failure.
#   usage: tests/ros2/build_check.sh [WORKSPACE]   (default: a temporary directory, removed)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
package=speed_advisor_msgs

# ament runs `python3` from PATH and needs the system one (it imports ament_package,
# installed for /usr/bin/python3 only): a pyenv or venv python3 first on PATH breaks it.
export PATH="/usr/bin:/bin:$PATH"
unset PYTHONPATH PYTHONHOME VIRTUAL_ENV
# The default (Jazzy) build is checked; a sourced distribution's ROS_DISTRO would pick another
# (check 7 sets it where it wants one).
unset ROS_DISTRO

fail() { echo "build_check: FAILED: $*" >&2; exit 1; }
step() { echo "build_check: $*"; }

for tool in colcon rosidl cmake gcc g++ cargo unshare ip; do
  command -v "$tool" >/dev/null || fail "$tool not found (scripts/test.sh installs the ROS 2 build packages)"
done

if [ $# -ge 1 ]; then
  ws=$1
  mkdir -p "$ws"
  ws=$(cd "$ws" && pwd)
else
  ws=$(mktemp -d -t rosidl_check.XXXXXX)
  trap 'rm -rf "$ws"' EXIT
fi
rm -rf "$ws/src" "$ws/build" "$ws/install" "$ws/log" "$ws/idl"
mkdir -p "$ws/src"

# The messages: whatever msg/ holds, as rosidl names them (CamelCase file stem) and as it
# names their headers (lower case with underscores).
mapfile -t messages < <(cd "$root/msg" && ls -1 -- *.msg | sed 's/\.msg$//' | sort)
[ ${#messages[@]} -gt 0 ] || fail "no .msg file in $root/msg"
snake() { # rosidl's convert_camel_case_to_lower_case_underscore
  sed -E 's/([a-z0-9])([A-Z])/\1_\2/g; s/([A-Z])([A-Z][a-z])/\1_\2/g' <<<"$1" | tr 'A-Z' 'a-z'
}
# A .msg file's field names in order: comment stripped, constants (NAME=VALUE) skipped.
fields() {
  sed 's/#.*//' "$1" | awk 'NF >= 2 && $2 !~ /=/ && $3 !~ /^=/ { printf " %s", $2 }'
}

cp -r "$here/standins/." "$ws/src/"
# The repository itself, as a user clones it into a workspace.
ln -s "$root" "$ws/src/speed-advisor"
cp -r "$here/check_msgs" "$ws/src/check_msgs"
{
  echo "// Written by tests/ros2/build_check.sh: one print_members call per message of msg/."
  echo "#pragma once"
  for m in "${messages[@]}"; do
    echo "#include \"$package/msg/$(snake "$m").hpp\""
    echo "#include \"$package/msg/detail/$(snake "$m")__rosidl_typesupport_introspection_cpp.hpp\""
  done
  echo "inline void print_all_members()"
  echo "{"
  for m in "${messages[@]}"; do
    echo "  print_members(\"$m\", ROSIDL_TYPESUPPORT_INTERFACE__MESSAGE_SYMBOL_NAME("
    echo "      rosidl_typesupport_introspection_cpp, $package, msg, $m)());"
  done
  echo "}"
} >"$ws/src/check_msgs/members.hpp"

cd "$ws"
# colcon build [ARGS]: the workspace's packages into one install tree, log kept on failure;
# tests not configured unless BUILD_TESTING=ON is in the environment.
build() {
  if ! colcon --log-base "$ws/log" build --merge-install "$@" \
      --cmake-args "-DBUILD_TESTING=${BUILD_TESTING:-OFF}" \
      >>"$ws/colcon.log" 2>&1; then
    tail -n 60 "$ws/colcon.log" >&2
    fail "colcon build $* (full log: $ws/colcon.log)"
  fi
}
step "colcon finds the repository's packages: speed_advisor_msgs and speed_advisor"
found=$(colcon --log-base /dev/null list --names-only --base-paths "$root" | sort | tr '\n' ' ')
[ "$found" = "speed_advisor speed_advisor_msgs " ] ||
  fail "colcon list in $root: '$found' (is tests/COLCON_IGNORE there?)"

step "colcon build: stand-ins and $package (${#messages[@]} messages: ${messages[*]}) in $ws"
build --packages-skip speed_advisor_msgs_check speed_advisor
install="$ws/install"
include="$install/include/$package/$package/msg"

step "C and C++ headers of every message exist and compile"
includes=()
for dir in "$install"/include/* /usr/include/rosidl_*; do includes+=("-I$dir"); done
for m in "${messages[@]}"; do
  s=$(snake "$m")
  for header in "$include/$s.h" "$include/$s.hpp"; do
    [ -f "$header" ] || fail "$m: $header not generated (is msg/$m.msg listed in msg/CMakeLists.txt?)"
  done
  echo "#include \"$package/msg/$s.h\"" |
    gcc -std=c11 -Wall -Werror -fsyntax-only "${includes[@]}" -x c - ||
    fail "$m: the C header does not compile"
  echo "#include \"$package/msg/$s.hpp\"" |
    g++ -std=c++17 -Wall -Werror -fsyntax-only "${includes[@]}" -x c++ - ||
    fail "$m: the C++ header does not compile"
done

step "rosidl translate parses every .msg"
mkdir -p "$ws/idl"
for m in "${messages[@]}"; do
  rosidl translate --to idl -o "$ws/idl" "$package" "$root:msg/$m.msg" >/dev/null ||
    fail "rosidl translate: msg/$m.msg"
  [ -s "$ws/idl/msg/$m.idl" ] || fail "rosidl translate wrote no msg/$m.idl"
done

step "colcon build: the C++ consumer tests/ros2/check_msgs"
build --packages-select speed_advisor_msgs_check
check="$install/lib/speed_advisor_msgs_check/check_msgs"
[ -x "$check" ] || fail "$check not built"
# The generated libraries are shared and live in the workspace.
export LD_LIBRARY_PATH="$install/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"

step "introspected C++ members are the .msg fields"
members=$("$check" members) || fail "check_msgs members"
for m in "${messages[@]}"; do
  want="$m:$(fields "$root/msg/$m.msg")"
  got=$(grep -E "^$m:" <<<"$members") || fail "check_msgs reports no members for $m"
  [ "$got" = "$want" ] || fail "members of $m: got '$got', want '$want'"
done

step "a C++ program fills a SpeedBump and prints it with to_yaml"
yaml=$("$check" bump 42 1 0.075 0.9 2.5 0.3 3 17.25 8.5 0.875 base_link 1700000000 250) ||
  fail "check_msgs bump"
# Each set value on its own line, in field order (fields added to SpeedBump later print
# at their defaults in between), and the top-level keys are exactly the .msg fields.
want=$(
  cat <<'EOF'
header:
  stamp:
    sec: 1700000000
    nanosec: 250
  frame_id: "base_link"
id: 42
shape: 1
height: 0.0750000
width: 0.900000
spacing: 2.50000
ramp: 0.300000
count: 3
distance: 17.2500
ego_speed: 8.50000
confidence: 0.875000
EOF
)
rest=$yaml
while IFS= read -r line; do
  grep -qxF -- "$line" <<<"$rest" || fail "to_yaml output lacks (in order) '$line'; it is:
$yaml"
  # Keep what follows the first exact match of this line.
  rest=$(awk -v want="$line" 'found { print } $0 == want && !found { found = 1 }' <<<"$rest")
done <<<"$want"
keys=$(awk -F: '/^[a-z_0-9]+:/ { printf " %s", $1 }' <<<"$yaml")
[ "$keys" = "$(fields "$root/msg/SpeedBump.msg")" ] ||
  fail "to_yaml keys '$keys' are not the SpeedBump fields '$(fields "$root/msg/SpeedBump.msg")'"

# check_node INSTALL: the node package as installed under INSTALL.
check_node() {
  local install=$1
  local lib="$install/lib/speed_advisor" share="$install/share/speed_advisor"
  local binary="${CARGO_TARGET_DIR:-$root/target}/release/speed-advisor"
  cmp -s "$lib/speed-advisor" "$binary" || fail "$lib/speed-advisor is not cargo's $binary"
  local version
  version=$(sed -n 's:.*<version>\(.*\)</version>.*:\1:p' "$share/package.xml")
  [ "$("$lib/speed-advisor" --version)" = "speed-advisor $version" ] ||
    fail "package.xml version $version is not the crate's ($("$lib/speed-advisor" --version))"

  step "  the ament index finds the node as ros2 run does, and the launch file's defaults"
  # ros2 run PACKAGE EXECUTABLE runs <get_package_prefix(PACKAGE)>/lib/PACKAGE/EXECUTABLE.
  local node
  node=$(AMENT_PREFIX_PATH="$install" python3 -c '
import os
from ament_index_python.packages import get_package_prefix
print(os.path.join(get_package_prefix("speed_advisor"), "lib", "speed_advisor", "speed_advisor"))
') || fail "ament_index_python: no package speed_advisor in $install"
  [ -x "$node" ] || fail "$node: not an executable"
  # The installed launch file, loaded as `ros2 launch speed_advisor speed_advisor.launch.py`
  # finds it (launch and launch_ros, not in Debian, stood in for: only its defaults are read).
  local defaults
  defaults=$(AMENT_PREFIX_PATH="$install" python3 -c '
import importlib.util, os, sys, types
from ament_index_python.packages import get_package_share_directory
for name in ("launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions"):
    module = types.ModuleType(name)
    module.__getattr__ = lambda attribute: object
    sys.modules[name] = module
path = os.path.join(get_package_share_directory("speed_advisor"), "launch", "speed_advisor.launch.py")
spec = importlib.util.spec_from_file_location("speed_advisor_launch", path)
launch = importlib.util.module_from_spec(spec)
spec.loader.exec_module(launch)
print(launch.EXECUTABLE)
print(launch.PARAMS_FILE)
') || fail "the installed launch file does not load"
  [ "$defaults" = "$lib/speed-advisor
$share/params/default.yaml" ] || fail "the installed launch file's defaults are not the installed files:
$defaults"

  step "  the installed node starts, is ready, and stops on SIGTERM (private network namespace)"
  # Only loopback exists in the namespace; the node writes no run log (empty log directory).
  local out
  out=$(NODE="$node" PARAMS="$share/params/default.yaml" unshare -n sh -c '
    ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo &&
    exec timeout --preserve-status -s TERM 3 "$NODE" --ros-args --params-file "$PARAMS" \
      -p node.log_directory:=' 2>&1) || fail "the node exited with status $?:
$out"
  grep -q "ready on domain" <<<"$out" || fail "the node never said it was ready:
$out"
  grep -q "SIGTERM: shutting down" <<<"$out" || fail "the node did not stop on SIGTERM:
$out"
}

step "colcon build: the node package speed_advisor (ament/, cargo build --release)"
build --packages-select speed_advisor
check_node "$install"
# Autoware's build instructions use --symlink-install: everything installed is then a link
# into the repository or the build folder.
step "colcon build --symlink-install: the node package and what it depends on, installed apart"
# Tests configured this time (colcon's default): `colcon test` would run the crate's tests.
BUILD_TESTING=ON build --packages-up-to speed_advisor --symlink-install \
  --build-base "$ws/build-symlink" --install-base "$ws/install-symlink"
[ -L "$ws/install-symlink/lib/speed_advisor/speed_advisor" ] ||
  fail "--symlink-install installed no link for the node"
check_node "$ws/install-symlink"
tests=$(ctest --test-dir "$ws/build-symlink/speed_advisor" -N) || fail "ctest -N in the node's build"
grep -q "Test #1: cargo_test" <<<"$tests" ||
  fail "colcon test would not run the crate's tests (ctest -N: $tests)"

step "the ROS 2 distribution picks the node's build (configured only): humble, the default, an unknown one"
# configure DIR [ROS_DISTRO]: cmake's configure step of ament/ alone, as colcon runs it.
configure() {
  ROS_DISTRO=${2:-} cmake -S "$root/ament" -B "$1" >"$1.log" 2>&1
}
cargo_rule() { cat "$1/CMakeFiles/speed_advisor_cargo.dir/build.make"; }
target=${CARGO_TARGET_DIR:-$root/target}
configure "$ws/configure-humble" humble || fail "configure for humble: $(tail -n 20 "$ws/configure-humble.log")"
grep -qF -- "build --release --locked --no-default-features --features humble --target-dir $target/humble" \
  <(cargo_rule "$ws/configure-humble") || fail "ROS_DISTRO=humble does not build cargo's humble feature into $target/humble"
configure "$ws/configure-default" || fail "configure without ROS_DISTRO: $(tail -n 20 "$ws/configure-default.log")"
grep -qF -- "build --release --locked --target-dir $target" <(cargo_rule "$ws/configure-default") ||
  fail "without ROS_DISTRO the build is not cargo's default one"
if configure "$ws/configure-foxy" foxy; then fail "ROS_DISTRO=foxy configured"; fi
grep -qF "'foxy' is not supported" "$ws/configure-foxy.log" || fail "no reason for refusing foxy: $(tail -n 20 "$ws/configure-foxy.log")"

step "passed"

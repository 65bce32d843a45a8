#!/usr/bin/env bash
# Builds the interface package speed_advisor_msgs (msg/) with the real ROS 2 toolchain
# (Debian 12's ament_cmake, rosidl, colcon) and checks what it generates:
#   1. colcon builds the stand-ins under tests/ros2/standins/ (builtin_interfaces, std_msgs,
#      rosidl_default_generators, rosidl_default_runtime: not in Debian) and msg/ in a
#      temporary workspace, then (after step 2) the C++ consumer tests/ros2/check_msgs/;
#   2. the C and C++ headers of every message in msg/ exist and compile (-fsyntax-only);
#   3. `rosidl translate` parses every .msg;
#   4. the consumer's members, from the C++ introspection type support, are the fields of
#      each .msg file, in order;
#   5. the consumer fills a SpeedBump and prints it with to_yaml: the output is checked.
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

fail() { echo "build_check: FAILED: $*" >&2; exit 1; }
step() { echo "build_check: $*"; }

for tool in colcon rosidl cmake gcc g++; do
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
cp -r "$root/msg" "$ws/src/$package"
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
# colcon build [ARGS]: the workspace's packages into one install tree, log kept on failure.
build() {
  if ! colcon --log-base "$ws/log" build --merge-install "$@" --cmake-args -DBUILD_TESTING=OFF \
      >>"$ws/colcon.log" 2>&1; then
    tail -n 60 "$ws/colcon.log" >&2
    fail "colcon build $* (full log: $ws/colcon.log)"
  fi
}
step "colcon build: stand-ins and $package (${#messages[@]} messages: ${messages[*]}) in $ws"
build --packages-skip speed_advisor_msgs_check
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

step "passed"

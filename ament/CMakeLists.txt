# The ROS 2 package `speed_advisor`: builds the Rust crate of the repository above this folder
# with cargo and installs what `ros2 run` and `ros2 launch` look for:
#   lib/speed_advisor/speed_advisor        the node (`ros2 run speed_advisor speed_advisor`)
#   lib/speed_advisor/speed-advisor        the command line, every subcommand (docs/cli.md)
#   share/speed_advisor/launch/speed_advisor.launch.py
#   share/speed_advisor/params/*.yaml
# and registers the crate's Rust tests for `colcon test` (below).
# The crate builds into the repository's own target folder (or SPEED_ADVISOR_CARGO_TARGET_DIR),
# so after `cargo build --release` in the repository colcon has nothing left to compile; for
# Humble into target/humble (below).
cmake_minimum_required(VERSION 3.18)
project(speed_advisor NONE)

find_package(ament_cmake REQUIRED)

get_filename_component(SPEED_ADVISOR_REPO "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)

# The ROS 2 distribution sets ros2-client's wire formats (Cargo.toml, [features]): the one
# sourced ($ROS_DISTRO) unless given (-DSPEED_ADVISOR_ROS_DISTRO=...); Jazzy without either.
if(DEFINED ENV{ROS_DISTRO} AND NOT "$ENV{ROS_DISTRO}" STREQUAL "")
  set(_distro "$ENV{ROS_DISTRO}")
else()
  set(_distro "jazzy")
endif()
set(SPEED_ADVISOR_ROS_DISTRO "${_distro}" CACHE STRING
  "ROS 2 distribution the node is built for: humble, jazzy, kilted or rolling")
if(SPEED_ADVISOR_ROS_DISTRO STREQUAL "humble")
  # Humble's 24-byte Gid. Its own target folder: a later plain `cargo build --release` in the
  # repository must not swap the node a --symlink-install links to.
  set(_features --no-default-features --features humble)
  set(_subdir "/humble")
elseif(SPEED_ADVISOR_ROS_DISTRO MATCHES "^(jazzy|kilted|rolling)$")
  set(_features)
  set(_subdir "")
else()
  message(FATAL_ERROR "speed_advisor: ROS 2 '${SPEED_ADVISOR_ROS_DISTRO}' is not supported: "
    "humble, jazzy, kilted or rolling (-DSPEED_ADVISOR_ROS_DISTRO=...)")
endif()
string(JOIN " " _features_text "" ${_features})
message(STATUS "speed_advisor: built for ROS 2 ${SPEED_ADVISOR_ROS_DISTRO}")

if(DEFINED ENV{CARGO_TARGET_DIR})
  set(_target_dir "$ENV{CARGO_TARGET_DIR}${_subdir}")
else()
  set(_target_dir "${SPEED_ADVISOR_REPO}/target${_subdir}")
endif()
set(SPEED_ADVISOR_CARGO_TARGET_DIR "${_target_dir}" CACHE PATH
  "cargo's target folder for the speed-advisor build")
find_program(CARGO_EXECUTABLE cargo HINTS "$ENV{HOME}/.cargo/bin" REQUIRED)

set(_binary "${SPEED_ADVISOR_CARGO_TARGET_DIR}/release/speed-advisor")
# Always run: cargo itself knows whether anything changed (a no-op takes a second).
add_custom_target(speed_advisor_cargo ALL
  COMMAND "${CARGO_EXECUTABLE}" build --release --locked ${_features}
    --target-dir "${SPEED_ADVISOR_CARGO_TARGET_DIR}"
  WORKING_DIRECTORY "${SPEED_ADVISOR_REPO}"
  COMMENT "cargo build --release --locked${_features_text} (${SPEED_ADVISOR_REPO})"
  USES_TERMINAL
  VERBATIM)

install(PROGRAMS "${_binary}" speed_advisor DESTINATION lib/${PROJECT_NAME})
install(FILES "${SPEED_ADVISOR_REPO}/launch/speed_advisor.launch.py"
  DESTINATION share/${PROJECT_NAME}/launch)
install(DIRECTORY "${SPEED_ADVISOR_REPO}/params/"
  DESTINATION share/${PROJECT_NAME}/params
  FILES_MATCHING PATTERN "*.yaml")

# `colcon test`: the crate's Rust tests, as `cargo test --release --locked` runs them (the whole
# suite, the DDS and ROS 2 checks included, is scripts/test.sh). Under colcon's build testing
# default (on), so `colcon build --cmake-args -DBUILD_TESTING=OFF` leaves it out.
if(BUILD_TESTING)
  find_package(ament_cmake_test REQUIRED)
  ament_add_test(cargo_test
    COMMAND "${CARGO_EXECUTABLE}" test --release --locked ${_features}
      --target-dir "${SPEED_ADVISOR_CARGO_TARGET_DIR}"
    WORKING_DIRECTORY "${SPEED_ADVISOR_REPO}"
    TIMEOUT 3600
    GENERATE_RESULT_FOR_RETURN_CODE_ZERO)
endif()

ament_package()

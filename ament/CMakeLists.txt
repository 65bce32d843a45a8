# The ROS 2 package `speed_advisor`: builds the Rust crate of the repository above this folder
# with cargo and installs what `ros2 run` and `ros2 launch` look for:
#   lib/speed_advisor/speed_advisor        the node (`ros2 run speed_advisor speed_advisor`)
#   lib/speed_advisor/speed-advisor        the command line, every subcommand (docs/cli.md)
#   share/speed_advisor/launch/speed_advisor.launch.py
#   share/speed_advisor/params/*.yaml
# and registers the crate's Rust tests for `colcon test` (below).
# The crate builds into the repository's own target folder (or SPEED_ADVISOR_CARGO_TARGET_DIR),
# so after `cargo build --release` in the repository colcon has nothing left to compile.
cmake_minimum_required(VERSION 3.18)
project(speed_advisor NONE)

find_package(ament_cmake REQUIRED)

get_filename_component(SPEED_ADVISOR_REPO "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
if(DEFINED ENV{CARGO_TARGET_DIR})
  set(_target_dir "$ENV{CARGO_TARGET_DIR}")
else()
  set(_target_dir "${SPEED_ADVISOR_REPO}/target")
endif()
set(SPEED_ADVISOR_CARGO_TARGET_DIR "${_target_dir}" CACHE PATH
  "cargo's target folder for the speed-advisor build")
find_program(CARGO_EXECUTABLE cargo HINTS "$ENV{HOME}/.cargo/bin" REQUIRED)

set(_binary "${SPEED_ADVISOR_CARGO_TARGET_DIR}/release/speed-advisor")
# Always run: cargo itself knows whether anything changed (a no-op takes a second).
add_custom_target(speed_advisor_cargo ALL
  COMMAND "${CARGO_EXECUTABLE}" build --release --locked
    --target-dir "${SPEED_ADVISOR_CARGO_TARGET_DIR}"
  WORKING_DIRECTORY "${SPEED_ADVISOR_REPO}"
  COMMENT "cargo build --release --locked (${SPEED_ADVISOR_REPO})"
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
    COMMAND "${CARGO_EXECUTABLE}" test --release --locked
      --target-dir "${SPEED_ADVISOR_CARGO_TARGET_DIR}"
    WORKING_DIRECTORY "${SPEED_ADVISOR_REPO}"
    TIMEOUT 3600
    GENERATE_RESULT_FOR_RETURN_CODE_ZERO)
endif()

ament_package()

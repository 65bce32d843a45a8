"""The repository's ROS 2 packages built by the real ROS 2 toolchain (Debian 12's ament_cmake,
rosidl and colcon, with the stand-ins under tests/ros2/standins/), the repository linked into
a workspace as a user clones it: tests/ros2/build_check.sh checks that colcon finds exactly
speed_advisor_msgs (msg/) and speed_advisor (ament/); for the interfaces, the generated C and
C++ headers, `rosidl translate`, the introspected members and a C++ program's to_yaml; for the
node, what it installs, that `ros2 run`'s lookup and the installed launch file find it, and
that it starts and stops from there."""

import subprocess
from pathlib import Path

SCRIPT = Path(__file__).with_name("build_check.sh")
# Well under a minute on 2 cores once the crate is built (scripts/test.sh builds it first, so
# colcon's cargo build has nothing to do); the bound also allows cargo a full release build.
TIMEOUT_S = 900


def test_packages_build_and_install_with_colcon(tmp_path):
    proc = subprocess.run(
        ["bash", str(SCRIPT), str(tmp_path / "ws")],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    report = f"stdout:\n{proc.stdout[-4000:]}\nstderr:\n{proc.stderr[-6000:]}"
    assert proc.returncode == 0, report
    assert proc.stdout.strip().splitlines()[-1] == "build_check: passed", report

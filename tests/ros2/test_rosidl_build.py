"""The interface package speed_advisor_msgs (msg/) built by the real ROS 2 toolchain
(Debian 12's ament_cmake, rosidl and colcon, with the stand-ins under tests/ros2/standins/):
tests/ros2/build_check.sh builds it in a temporary workspace and checks the generated C and
C++ headers, `rosidl translate`, the introspected members and a C++ program's to_yaml."""

import subprocess
from pathlib import Path

SCRIPT = Path(__file__).with_name("build_check.sh")
# The build takes well under a minute on 2 cores; the bound only stops a hung toolchain.
TIMEOUT_S = 170


def test_interface_package_builds_with_rosidl(tmp_path):
    proc = subprocess.run(
        ["bash", str(SCRIPT), str(tmp_path / "ws")],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    report = f"stdout:\n{proc.stdout[-4000:]}\nstderr:\n{proc.stderr[-6000:]}"
    assert proc.returncode == 0, report
    assert proc.stdout.strip().splitlines()[-1] == "build_check: passed", report

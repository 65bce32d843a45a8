"""A node started with no parameters writes its run log under $ROS_HOME/speed_advisor (ROS_HOME
defaulting to ~/.ros), as a rosbag2 bag directory finished at SIGTERM. The node runs inside a
private network namespace (loopback only), bounded in time."""

import os
import sys
from pathlib import Path

from mcap.reader import make_reader

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import in_netns  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))

# Starts the node, waits (bounded) for its run directory, stops it with SIGTERM.
SCENARIO = r"""
import os, signal, subprocess, sys, time
from pathlib import Path
binary, expected = sys.argv[1], Path(sys.argv[2])
node = subprocess.Popen([binary, "run"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
deadline = time.monotonic() + 20
while time.monotonic() < deadline and not list(expected.glob("speed_advisor_*/*.mcap")):
    time.sleep(0.1)
time.sleep(0.5)
node.send_signal(signal.SIGTERM)
try:
    _, err = node.communicate(timeout=20)
except subprocess.TimeoutExpired:
    node.kill()
    _, err = node.communicate()
print(node.returncode)
print(err[-3000:], file=sys.stderr)
"""


def run_node(env, expected):
    env = {k: v for k, v in os.environ.items() if k not in ("ROS_HOME", "HOME")} | env
    proc = in_netns([sys.executable, "-c", SCENARIO, BINARY, str(expected)], timeout_s=60, env=env)
    assert proc.stdout.strip() == "0", f"exit {proc.stdout!r}\n{proc.stderr}"
    runs = [p for p in expected.iterdir() if p.is_dir()]
    assert len(runs) == 1, runs
    (run,) = runs
    assert run.name.startswith("speed_advisor_") and run.name.endswith("Z")
    assert (run / "metadata.yaml").is_file(), list(run.iterdir())
    assert (run / f"{run.name}_0.mcap").is_file()
    return run


def test_ros_home_is_honoured(tmp_path):
    run_node({"HOME": str(tmp_path / "home"), "ROS_HOME": str(tmp_path / "roshome")}, tmp_path / "roshome" / "speed_advisor")
    assert not (tmp_path / "home").exists()


def test_without_ros_home_the_log_goes_to_home_dot_ros(tmp_path):
    run = run_node({"HOME": str(tmp_path)}, tmp_path / ".ros" / "speed_advisor")
    text = (run / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in text and "/diagnostics" in text, text
    with open(run / f"{run.name}_0.mcap", "rb") as f:
        metadata = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert metadata["speed_advisor.parameters"]["use_sim_time"] == "false", metadata

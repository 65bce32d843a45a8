"""Replay-publish scenario, run inside a private network namespace by
test_replay_publish.py: the node runs; `speed-advisor replay BAG --publish` plays the bag's
SpeedBumps onto DDS; a Cyclone DDS reader collects the node's advisories. With `clock`, the
node runs with `use_sim_time:=true`, the player adds `--clock 50`, and a Cyclone reader
collects /clock as well. Prints one JSON object with what it saw.

    usage: scenario_publish.py NODE_BINARY BAG LOG_PATH [clock]
Every wait is bounded; the node is stopped with SIGTERM at the end (and dies with this
process in any case)."""

import os
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import emit, Clock_, stop_node, DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, STATUS, SpeedAdvisory_, assert_in_private_netns, start_node  # noqa: E402

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

binary, bag, log_path = sys.argv[1], sys.argv[2], sys.argv[3]
with_clock = sys.argv[4:] == ["clock"]
result = {"advisories": [], "clock_ns": [], "errors": []}


node = start_node(binary, (["-p", "use_sim_time:=true"] if with_clock else []) + [
    "-p", "optimiser.population:=16", "-p", "optimiser.generations:=4", "-p", "optimiser.clones:=4",
], log_path)
dp = DomainParticipant(0)
reader = DataReader(dp, Topic(dp, "rt/speed_advisory", SpeedAdvisory_),
                    qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(100)))
# rclcpp's ClockQoS is best effort; a deep history so that no tick is overwritten between takes.
clock_reader = DataReader(dp, Topic(dp, "rt/clock", Clock_),
                          qos=Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1000)))
try:
    wait_for_discovery(node, readers=[reader])
except DiscoveryError as e:
    result["errors"].append(str(e))
    node.send_signal(signal.SIGTERM)
    emit(result, 2)

player = subprocess.Popen([binary, "replay", bag, "--publish", "--rate", "2", "--wait-for-subscriber", "15"]
                          + (["--clock", "50"] if with_clock else []),
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def take_clock():
    # The player's exit disposes its writer: an invalid sample, not a time.
    for c in clock_reader.take(1000):
        if isinstance(c, Clock_):
            result["clock_ns"].append(c.clock.sec * 10**9 + c.clock.nanosec)


def ids(status=None):
    return {a["bump_id"] for a in result["advisories"] if status is None or a["status"] == status}


deadline = time.monotonic() + 45.0
while time.monotonic() < deadline:
    for s in reader.take(100):
        result["advisories"].append({"bump_id": s.bump_id, "status": STATUS.get(s.status, s.status), "speed": s.speed, "reason": s.reason,
                                     "stamp_ns": s.header.stamp.sec * 10**9 + s.header.stamp.nanosec})
    take_clock()
    if player.poll() is not None and {1, 2} <= ids("OPTIMAL") and 90 in ids("REJECTED"):
        break
    time.sleep(0.02)
take_clock()
try:
    out, err = player.communicate(timeout=30)
    result["player"] = {"code": player.returncode, "stdout": out, "stderr": err}
except subprocess.TimeoutExpired:
    player.kill()
    result["errors"].append("replay --publish did not finish")
result["node_exit"] = stop_node(node)
emit(result, 0)

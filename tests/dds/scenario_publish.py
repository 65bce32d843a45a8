"""Replay-publish scenario, run inside a private network namespace by
test_replay_publish.py: the node runs; `speed-advisor replay BAG --publish` plays the bag's
SpeedBumps onto DDS; a Cyclone DDS reader collects the node's advisories. Prints one JSON
object with what it saw.

    usage: scenario_publish.py NODE_BINARY BAG LOG_PATH
Every wait is bounded; the node is stopped with SIGTERM at the end (and dies with this
process in any case)."""

import json
import os
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import stop_node, DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, STATUS, SpeedAdvisory_, assert_in_private_netns, start_node  # noqa: E402

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

binary, bag, log_path = sys.argv[1], sys.argv[2], sys.argv[3]
result = {"advisories": [], "errors": []}


def emit(code=0):
    print(json.dumps(result))
    sys.exit(code)


node = start_node(binary, [
    "-p", "optimiser.population:=16", "-p", "optimiser.generations:=4", "-p", "optimiser.clones:=4",
], log_path)
dp = DomainParticipant(0)
reader = DataReader(dp, Topic(dp, "rt/speed_advisory", SpeedAdvisory_),
                    qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(100)))
try:
    wait_for_discovery(node, readers=[reader])
except DiscoveryError as e:
    result["errors"].append(str(e))
    node.send_signal(signal.SIGTERM)
    emit(2)

player = subprocess.Popen([binary, "replay", bag, "--publish", "--rate", "2", "--wait-for-subscriber", "15"],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def ids(status=None):
    return {a["bump_id"] for a in result["advisories"] if status is None or a["status"] == status}


deadline = time.monotonic() + 45.0
while time.monotonic() < deadline:
    for s in reader.take(100):
        result["advisories"].append({"bump_id": s.bump_id, "status": STATUS.get(s.status, s.status), "speed": s.speed, "reason": s.reason})
    if player.poll() is not None and {1, 2} <= ids("OPTIMAL") and 90 in ids("REJECTED"):
        break
    time.sleep(0.02)
try:
    out, err = player.communicate(timeout=30)
    result["player"] = {"code": player.returncode, "stdout": out, "stderr": err}
except subprocess.TimeoutExpired:
    player.kill()
    result["errors"].append("replay --publish did not finish")
result["node_exit"] = stop_node(node)
emit(0)

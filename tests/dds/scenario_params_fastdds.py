"""Parameter services the rmw_fastrtps way, run inside a private network namespace by
test_param_services.py: starts the node, runs the Fast DDS peer (fastdds_params_peer.cpp,
built by the test: parameter services, then a SpeedBump in and its advice out) against it,
stops the node. Prints one JSON object: the peer's, plus the
node's exit.

    usage: scenario_params_fastdds.py NODE_BINARY LOG_PATH PEER_BINARY NAME START NEW
Every wait is bounded; the node dies with this process in any case."""

import json
import os
import signal
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import stop_node, STATUS, assert_in_private_netns, start_node  # noqa: E402

assert_in_private_netns()
binary, log_path, peer, name, start, new = sys.argv[1:7]
node = start_node(binary, [
    "-p", f"{name}:={start}",
    "-p", "node.optimisation_budget_s:=5.0",
    "-p", "optimiser.generations:=4",
    "-p", "node.provisional_period_s:=0.2",
], log_path)
try:
    proc = subprocess.run([peer, name, start, new], capture_output=True, text=True, timeout=60)
    lines = proc.stdout.strip().splitlines()
    result = json.loads(lines[-1]) if lines else {"errors": [f"peer printed nothing (exit {proc.returncode}): {proc.stderr[-2000:]}"]}
except subprocess.TimeoutExpired:
    result = {"errors": ["the Fast DDS peer did not finish within 60 s"]}
for a in result.get("advisories", []):
    a["status"] = STATUS.get(a["status"], a["status"])
result["node_exit"] = stop_node(node)
print(json.dumps(result))

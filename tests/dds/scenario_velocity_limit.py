"""Autoware velocity-limit output, run inside a private network namespace by
test_velocity_limit.py: a Cyclone "perception" writer detects one field at 10 Hz, far away
until the node's advice for it has settled, then approaching (the distance shrinking 0.5 m per
detection at 5 m/s), then stops detecting so that the dead reckoning carries the car past it; then a step-like
block that no speed crosses within the limits, far away and then close.
A Cyclone reader with Autoware's DDS names takes the VelocityLimit and VelocityLimitClearCommand
samples. Prints one JSON object with what it saw.

    usage: scenario_velocity_limit.py NODE_BINARY LOG_PATH on|off
Every wait is bounded; the node is stopped with SIGTERM at the end."""

import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import emit, stop_node, DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, STATUS, SpeedAdvisory_, SpeedBump_, VelocityLimit_, VelocityLimitClearCommand_, LIMIT_TOPIC, CLEAR_TOPIC, assert_in_private_netns, start_node  # noqa: E402

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


binary, log_path, mode = sys.argv[1], sys.argv[2], sys.argv[3]
result = {"advisories": [], "limits": [], "clears": [], "errors": [], "events": {}}
ROAD = dict(shape=0, height=0.015, width=0.5, spacing=0.5, ramp=0.0, count=3)
# A step-like block, 10 cm high and 0.3 m long: no point meets the limits.
BLOCK = dict(shape=2, height=0.10, width=0.3, spacing=0.0, ramp=0.0, count=1)
EGO_MPS = 5.0
MARGIN_M = 15.0


args = [
    "-p", "optimiser.generations:=6",
    "-p", "optimiser.population:=10",
    "-p", "node.provisional_period_s:=0.0",
    "-p", f"node.velocity_limit_margin_m:={MARGIN_M}",
    "-p", "node.velocity_limit_use_constraints:=true",
    "-p", "node.velocity_limit_min_acceleration_mps2:=-1.5",
    "-p", "node.log_directory:=",
]
if mode == "on":
    args += ["-p", f"node.velocity_limit_topic:={LIMIT_TOPIC}"]
node = start_node(binary, args, log_path)

reliable = Policy.Reliability.Reliable(duration(seconds=1))
latched = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(100))
dp = DomainParticipant(0)
writer = DataWriter(dp, Topic(dp, "rt/speed_bump", SpeedBump_),
                    qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10)))
advice = DataReader(dp, Topic(dp, "rt/speed_advisory", SpeedAdvisory_), qos=latched)
limits = DataReader(dp, Topic(dp, "rt" + LIMIT_TOPIC, VelocityLimit_), qos=latched)
clears = DataReader(dp, Topic(dp, "rt" + CLEAR_TOPIC, VelocityLimitClearCommand_), qos=latched)

try:
    wait_for_discovery(node, [writer], [advice, limits, clears] if mode == "on" else [advice])
except DiscoveryError as e:
    result["errors"].append(str(e))
    node.send_signal(signal.SIGTERM)
    emit(result, 2)
# Off: give the node's (absent) writers time to be discovered before watching.
result["limit_writers"] = limits.get_subscription_matched_status().current_count


def take(distance):
    now = time.monotonic()
    for a in advice.take(100):
        result["advisories"].append({"bump_id": a.bump_id, "status": STATUS.get(a.status, a.status),
                                     "speed": a.speed, "feasible": a.feasible,
                                     "metrics_computed": a.metrics_computed,
                                     "t": now, "distance": distance})
    for m in limits.take(100):
        result["limits"].append({"max_velocity": m.max_velocity, "sender": m.sender,
                                 "use_constraints": m.use_constraints,
                                 "min_acceleration": m.constraints.min_acceleration,
                                 "t": now, "distance": distance,
                                 "advice_count": len(result["advisories"])})
    for c in clears.take(100):
        result["clears"].append({"command": c.command, "sender": c.sender, "t": now, "distance": distance})


def detect(distance, bump_id=1, road=ROAD):
    writer.write(SpeedBump_(id=bump_id, distance=distance, ego_speed=EGO_MPS, confidence=0.9, **road))


# 1. Far away until OPTIMAL advice (at most 30 s).
deadline = time.monotonic() + 30.0
while time.monotonic() < deadline and not any(a["status"] == "OPTIMAL" for a in result["advisories"]):
    detect(200.0)
    take(200.0)
    time.sleep(0.1)
if not any(a["status"] == "OPTIMAL" for a in result["advisories"]):
    result["errors"].append("no OPTIMAL advice within 30 s")
# 2. Approach at 5 m/s, detected at 10 Hz, from 40 m to 2 m.
distance = 40.0
result["events"]["approach"] = time.monotonic()
while distance >= 2.0:
    detect(distance)
    t_end = time.monotonic() + 0.1
    while time.monotonic() < t_end:
        take(distance)
        time.sleep(0.01)
    distance -= EGO_MPS * 0.1
# 3. No more detections: dead reckoning passes the field (2 m + 2.5 m field + wheelbase at
# 5 m/s: about 1.5 s); watch for 4 s.
result["events"]["last_detection"] = time.monotonic()
t_end = time.monotonic() + 4.0
while time.monotonic() < t_end:
    take(None)
    time.sleep(0.02)
# 4. The block: far away until OPTIMAL (infeasible), then 5 m out, within its braking
# distance plus the margin: the limit goes out, for 1 s.
if mode == "on":
    result["events"]["block"] = time.monotonic()
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and not any(a["bump_id"] == 2 and a["status"] == "OPTIMAL"
                                                  for a in result["advisories"]):
        detect(200.0, 2, BLOCK)
        take(200.0)
        time.sleep(0.1)
    detect(5.0, 2, BLOCK)
    t_end = time.monotonic() + 1.0
    while time.monotonic() < t_end:
        take(5.0)
        time.sleep(0.02)

result["node_exit"] = stop_node(node)
emit(result, 0)

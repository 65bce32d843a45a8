"""The A -> B -> A scenario of issue 11, run inside a private network namespace by
test_retarget.py: a Cyclone "perception" writer sends road A at 10 Hz until the node's OPTIMAL
advice for it arrives, then road B, and then A again just as the optimiser's last generation
on B starts (the generation before it seen on /speed_advisor/trace), re-detecting A at 10 Hz
until the node has settled. Prints one JSON object with what it saw.

    usage: scenario_retarget.py NODE_BINARY LOG_PATH GENERATIONS
Every wait is bounded; the node is stopped with SIGTERM at the end."""

import os
import signal
import sys
import time
from dataclasses import dataclass, field

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import emit, stop_node, DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, STATUS, Header_, SpeedAdvisory_, SpeedBump_, assert_in_private_netns, start_node

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import float64, uint32  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


@dataclass
class OptimiserTrace_(IdlStruct, typename="speed_advisor_msgs::msg::dds_::OptimiserTrace_"):
    header: Header_ = field(default_factory=Header_)
    bump_id: uint32 = 0
    generation: uint32 = 0
    best_affinity: float64 = 0.0
    best_speed: float64 = 0.0
    best_damping_front: float64 = 0.0
    best_damping_rear: float64 = 0.0
    mean_affinity: float64 = 0.0
    evaluations: uint32 = 0


binary, log_path, generations = sys.argv[1], sys.argv[2], int(sys.argv[3])
result = {"advisories": [], "traces": [], "errors": [], "events": {}}
# Counted fields: short windows, so each generation takes milliseconds and the test seconds.
ROAD_A = dict(shape=0, height=0.015, width=0.5, spacing=0.5, ramp=0.0, count=3)
ROAD_B = dict(shape=0, height=0.04, width=0.9, spacing=0.5, ramp=0.0, count=3)
result["road_a"] = ROAD_A
result["road_b"] = ROAD_B


node = start_node(binary, [
    "-p", f"optimiser.generations:={generations}",
    "-p", "optimiser.population:=10",
    "-p", "node.optimisation_budget_s:=60.0",
    "-p", "node.provisional_period_s:=0.0",
    "-p", "node.track_expiry_s:=60.0",
    "--log-level", "warn",
], log_path)

reliable = Policy.Reliability.Reliable(duration(seconds=1))
dp = DomainParticipant(0)
writer = DataWriter(dp, Topic(dp, "rt/speed_bump", SpeedBump_),
                    qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10)))
reader = DataReader(dp, Topic(dp, "rt/speed_advisory", SpeedAdvisory_),
                    qos=Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(100)))
traces = DataReader(dp, Topic(dp, "rt/speed_advisor/trace", OptimiserTrace_),
                    qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(100)))

try:
    wait_for_discovery(node, [writer], [reader, traces])
except DiscoveryError as e:
    result["errors"].append(str(e))
    node.send_signal(signal.SIGTERM)
    emit(result, 2)


def take():
    now = time.monotonic()
    for a in reader.take(100):
        result["advisories"].append({
            "bump_id": a.bump_id, "status": STATUS.get(a.status, a.status), "speed": a.speed,
            "damping_front": a.damping_front, "damping_rear": a.damping_rear,
            "objective": a.objective, "reason": a.reason, "t": now,
        })
    for t in traces.take(100):
        result["traces"].append({"bump_id": t.bump_id, "generation": t.generation, "t": now})


def detect(road):
    writer.write(SpeedBump_(id=1, distance=1500.0, ego_speed=2.0, confidence=0.9, **road))


def run_until(road, until_s, stop):
    """Detects `road` at 10 Hz, taking samples every 10 ms, until `stop()` or the deadline."""
    next_detection = 0.0
    while time.monotonic() < until_s:
        now = time.monotonic()
        if now >= next_detection:
            detect(road)
            next_detection = now + 0.1
        take()
        if stop():
            return True
        time.sleep(0.01)
    return False


# 1. A until OPTIMAL.
if not run_until(ROAD_A, time.monotonic() + 30.0,
                 lambda: any(a["status"] == "OPTIMAL" for a in result["advisories"])):
    result["errors"].append("no OPTIMAL advice for road A within 30 s")
# 2. B, until the trace shows the generation before the last one on B: the last then runs.
t_b = time.monotonic()
result["events"]["b_sent"] = t_b
n_traces = len(result["traces"])
detect(ROAD_B)


def last_generation_started():
    return any(t["generation"] == generations - 1 for t in result["traces"][n_traces:])


if not run_until(ROAD_B, time.monotonic() + 30.0, last_generation_started):
    result["errors"].append("the trace never showed B's last generation starting")
# 3. A again, at once, then at 10 Hz for a while after the node has gone quiet.
result["events"]["a_again_sent"] = time.monotonic()
quiet_since = [time.monotonic()]
seen = [len(result["advisories"])]


def settled():
    if len(result["advisories"]) != seen[0]:
        seen[0] = len(result["advisories"])
        quiet_since[0] = time.monotonic()
    return time.monotonic() - quiet_since[0] > 3.0


if not run_until(ROAD_A, time.monotonic() + 40.0, settled):
    result["errors"].append("advice did not settle within 40 s of A again")

result["node_exit"] = stop_node(node)
emit(result, 0)

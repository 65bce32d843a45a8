"""Simulated time, run inside a private network namespace by test_sim_time.py: the node runs
with `use_sim_time:=true` and the velocity-limit output on; a Cyclone writer publishes
`/clock` the way `ros2 bag play --clock` does (`rosgraph_msgs/msg/Clock`, best effort, keep
last 1), held at 1000 s, then moved on. A Cyclone "perception" writer detects one field far
away until the advice has settled (stamped 0.4 s before the held time: the advice's distance
makes up the latency), then once 10 m ahead (unstamped), and then no more: the node must
dead-reckon the car on the simulated clock (standing still while it holds, past the field once
it has moved on), stamp every message with it and time its diagnostics on it. Then a Cyclone client sets `use_sim_time`
to false at run time (the set_parameters service, rmw_cyclonedds's form), as `ros2 param set`
does, while /clock goes on: a second field's advice must carry the system clock's stamps.
Prints one JSON object with what it saw.

    usage: scenario_sim_time.py NODE_BINARY LOG_PATH
Every wait is bounded; the node is stopped with SIGTERM at the end."""

import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import (emit, call_service, stop_node, DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, STATUS,  # noqa: E402
                    DiagnosticArray_, Header_, SpeedAdvisory_, SpeedBump_, Time_, Clock_, VelocityLimit_,
                    VelocityLimitClearCommand_,
                    LIMIT_TOPIC, CLEAR_TOPIC, PARAMETER_BOOL, Parameter_, ParameterValue_,
                    SetParametersReplyCyclone_, SetParametersRequestCyclone_, assert_in_private_netns, start_node)

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


binary, log_path = sys.argv[1], sys.argv[2]
result = {"advisories": [], "limits": [], "clears": [], "diagnostics": [], "errors": [], "events": {}}
ROAD = dict(shape=0, height=0.015, width=0.5, spacing=0.5, ramp=0.0, count=3)
EGO_MPS = 5.0
T0_S = 1000
LATENCY_S = 0.4


node = start_node(binary, [
    "-p", "use_sim_time:=true",
    "-p", "optimiser.generations:=6",
    "-p", "optimiser.population:=10",
    "-p", "node.provisional_period_s:=0.0",
    "-p", "node.velocity_limit_margin_m:=15.0",
    "-p", f"node.velocity_limit_topic:={LIMIT_TOPIC}",
    # The run log beside the node's stderr log (the test reads its parameters).
    "-p", f"node.log_directory:={os.path.join(os.path.dirname(log_path), 'runlog')}",
], log_path)

reliable = Policy.Reliability.Reliable(duration(seconds=1))
latched = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(100))
dp = DomainParticipant(0)
# rclcpp's ClockQoS, which the bag player's clock publisher uses.
clock_writer = DataWriter(dp, Topic(dp, "rt/clock", Clock_),
                          qos=Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1)))
writer = DataWriter(dp, Topic(dp, "rt/speed_bump", SpeedBump_),
                    qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10)))
advice = DataReader(dp, Topic(dp, "rt/speed_advisory", SpeedAdvisory_), qos=latched)
limits = DataReader(dp, Topic(dp, "rt" + LIMIT_TOPIC, VelocityLimit_), qos=latched)
clears = DataReader(dp, Topic(dp, "rt" + CLEAR_TOPIC, VelocityLimitClearCommand_), qos=latched)
volatile = Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10))
diagnostics = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray_),
                         qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(100)))
set_w = DataWriter(dp, Topic(dp, "rq/speed_advisor/set_parametersRequest", SetParametersRequestCyclone_),
                   qos=volatile)
set_r = DataReader(dp, Topic(dp, "rr/speed_advisor/set_parametersReply", SetParametersReplyCyclone_),
                   qos=volatile)

try:
    # The clock writer matches only a reader of rosgraph_msgs/msg/Clock.
    wait_for_discovery(node, [writer, clock_writer, set_w], [advice, limits, clears, set_r, diagnostics])
except DiscoveryError as e:
    result["errors"].append(str(e))
    node.send_signal(signal.SIGTERM)
    emit(result, 2)

sim_s = float(T0_S)


def stamp_s(t):
    return t.sec + t.nanosec * 1e-9


def tick(seconds, distance):
    """Publishes the simulated clock every 10 ms for `seconds` of wall time, taking what
    arrives."""
    t_end = time.monotonic() + seconds
    while True:
        sec = int(sim_s)
        clock_writer.write(Clock_(clock=Time_(sec=sec, nanosec=round((sim_s - sec) * 1e9))))
        now = time.monotonic()
        for a in advice.take(100):
            result["advisories"].append({"bump_id": a.bump_id, "status": STATUS.get(a.status, a.status),
                                         "stamp": stamp_s(a.header.stamp), "sim": sim_s, "wall": time.time(),
                                         "distance_to_bump": a.distance_to_bump, "distance": distance})
        for m in limits.take(100):
            result["limits"].append({"stamp": stamp_s(m.stamp), "sim": sim_s, "t": now, "distance": distance})
        for d in diagnostics.take(100):
            result["diagnostics"].append({"stamp": stamp_s(d.header.stamp), "sim": sim_s, "wall": time.time()})
        for c in clears.take(100):
            result["clears"].append({"stamp": stamp_s(c.stamp), "sim": sim_s, "t": now, "distance": distance})
        if now >= t_end:
            return
        time.sleep(0.01)


def detect(distance, bump_id=1, stamp_s=None):
    """One detection; `stamp_s` (s) its header.stamp, unset if None."""
    header = Header_()
    if stamp_s is not None:
        sec = int(stamp_s)
        header = Header_(stamp=Time_(sec=sec, nanosec=round((stamp_s - sec) * 1e9)))
    writer.write(SpeedBump_(header=header, id=bump_id, distance=distance, ego_speed=EGO_MPS, confidence=0.9,
                            **ROAD))


# 1. The clock at T0 before anything else, then detections 200 m out until OPTIMAL (30 s),
# each measured LATENCY_S before T0 (stamped then): the car had driven on since.
tick(0.5, None)
deadline = time.monotonic() + 30.0
while time.monotonic() < deadline and not any(a["status"] == "OPTIMAL" for a in result["advisories"]):
    detect(200.0, stamp_s=T0_S - LATENCY_S)
    tick(0.1, 200.0)
if not any(a["status"] == "OPTIMAL" for a in result["advisories"]):
    result["errors"].append("no OPTIMAL advice within 30 s")
# 2. One detection 10 m out (within the limit's margin), then none; the simulated clock holds
# for 5 s of wall time, longer than the car would need on the wall clock to pass the field
# (10 m + 2.5 m field + wheelbase at 5 m/s: about 3 s).
detect(10.0)
result["events"]["last_detection"] = time.monotonic()
tick(5.0, 10.0)
result["events"]["held"] = time.monotonic()
# 3. One simulated second on (5 m driven, the field still ahead), then ten.
sim_s = T0_S + 1.0
tick(1.0, None)
result["events"]["one_second"] = time.monotonic()
sim_s = T0_S + 10.0
tick(2.0, None)
# 4. use_sim_time off at run time; /clock goes on at T0 + 10 s, as a bag player's would.
switch = SetParametersRequestCyclone_(parameters=[Parameter_(
    name="use_sim_time", value=ParameterValue_(type=PARAMETER_BOOL, bool_value=False))])
reply, _ = call_service(set_w, set_r, switch, client_id=0x5151, seq=1)
result["switch"] = None if reply is None else [{"successful": r.successful, "reason": r.reason}
                                               for r in reply.results]
result["events"]["switched"] = time.time()
# A second field, detected until its advice is OPTIMAL (30 s at most).
deadline = time.monotonic() + 30.0
while time.monotonic() < deadline and not any(
        a["bump_id"] == 2 and a["status"] == "OPTIMAL" for a in result["advisories"]):
    detect(200.0, bump_id=2)
    tick(0.1, 200.0)
# Two seconds more on the system clock (its diagnostics).
tick(2.5, None)

result["node_exit"] = stop_node(node)
emit(result, 0)

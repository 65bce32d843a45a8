"""Interop scenario, run inside a private network namespace by test_node_interop.py: a Cyclone
DDS "perception" writer publishes SpeedBump samples to the node (the first unstamped, the
last stamped 0.8 s before it is sent), Cyclone readers take its
SpeedAdvisory and DiagnosticArray samples. Prints one JSON object with what it saw.

    usage: scenario_interop.py NODE_BINARY LOG_PATH RUN_LOG_DIR
Every wait is bounded; the node is stopped with SIGTERM at the end (and dies with this
process in any case)."""

import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import (emit, stop_node, DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, STATUS, DiagnosticArray_, Header_,
                    SpeedAdvisory_, SpeedBump_, Time_,
                    assert_in_private_netns, start_node)

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

binary, log_path, run_log_dir = sys.argv[1], sys.argv[2], sys.argv[3]
result = {"advisories": [], "late": [], "diagnostics": [], "errors": [], "endpoints": {}}


def as_dict(a):
    return {
        "bump_id": a.bump_id, "status": STATUS.get(a.status, a.status), "speed": a.speed,
        "damping_front": a.damping_front, "damping_rear": a.damping_rear, "objective": a.objective,
        "required_deceleration": a.required_deceleration, "distance_to_bump": a.distance_to_bump,
        "generations": a.generations, "evaluations": a.evaluations, "warm_started": a.warm_started,
        "reason": a.reason, "t": time.monotonic(),
        "objective_mode": a.objective_mode, "paper_objective": a.paper_objective,
        "metrics_computed": a.metrics_computed, "worst_mtvv_mps2": a.worst_mtvv_mps2,
        "worst_vdv_mps1_75": a.worst_vdv_mps1_75, "min_tyre_load_ratio": a.min_tyre_load_ratio,
        "max_deflection_m": a.max_deflection_m, "feasible": a.feasible, "limited_by": a.limited_by,
    }


node = start_node(binary, [
    "-p", "node.optimisation_budget_s:=5.0",
    "-p", "optimiser.generations:=4",
    "-p", "node.provisional_period_s:=0.2",
    "-p", "node.road_speed_limit_mps:=8.0",
    "-p", "node.diagnostics_period_s:=0.5",
    "-p", f"node.log_directory:={run_log_dir}",
], log_path)

reliable = Policy.Reliability.Reliable(duration(seconds=1))
dp = DomainParticipant(0)
bump_topic = Topic(dp, "rt/speed_bump", SpeedBump_)
advice_topic = Topic(dp, "rt/speed_advisory", SpeedAdvisory_)
diag_topic = Topic(dp, "rt/diagnostics", DiagnosticArray_)
writer = DataWriter(dp, bump_topic, qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10)))
advice_qos = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(50))
reader = DataReader(dp, advice_topic, qos=advice_qos)
diag_reader = DataReader(dp, diag_topic, qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10)))
# What the node's endpoints announce in discovery (SEDP), read by Cyclone: the QoS its run log
# must record. History is not announced, so only reliability and durability are kept.
endpoint_readers = {kind: BuiltinDataReader(dp, topic) for kind, topic in
                    (("writer", BuiltinTopicDcpsPublication), ("reader", BuiltinTopicDcpsSubscription))}


def take_endpoints():
    for kind, r in endpoint_readers.items():
        for e in r.take(50):
            if e.participant_key != dp.guid and e.topic_name.startswith("rt/"):
                result["endpoints"][f"{kind} {e.topic_name}"] = {
                    "reliability": type(e.qos[Policy.Reliability]).__name__.rsplit(".", 1)[-1],
                    "durability": str(e.qos[Policy.Durability]).rsplit(".", 1)[-1],
                }

try:
    result["discovery_s"] = wait_for_discovery(node, [writer], [reader],
                                               what="the node's speed_bump reader and speed_advisory writer")
except DiscoveryError as e:
    result["errors"].append(str(e))
    node.send_signal(signal.SIGTERM)
    emit(result, 2)


def pump(until, stop=lambda: False):
    while time.monotonic() < until and not stop():
        take_endpoints()
        for s in reader.take(50):
            result["advisories"].append(as_dict(s))
        for d in diag_reader.take(10):
            for st in d.status:
                result["diagnostics"].append({"name": st.name, "level": st.level, "message": st.message,
                                              "values": {kv.key: kv.value for kv in st.values}})
        time.sleep(0.01)


def of(bump_id):
    return [a for a in result["advisories"] if a["bump_id"] == bump_id]


def final(bump_id):
    return any(a["status"] == "OPTIMAL" or "refinement stopped" in a["reason"] for a in of(bump_id))


LATENCY_S = 0.8
field = dict(shape=0, height=0.015, width=0.5, spacing=0.5, ramp=0.0, count=6, distance=40.0, ego_speed=12.0, confidence=0.9)
result["sent_1"] = time.monotonic()
writer.write(SpeedBump_(id=1, **field))
pump(time.monotonic() + 30.0, lambda: final(1))

bad = {
    101: dict(field, height=float("nan")),
    102: dict(field, width=-0.5),
    103: dict(field, shape=7),
    104: dict(field, count=1_000_000),
}
for bump_id, f in bad.items():
    writer.write(SpeedBump_(id=bump_id, **f))
pump(time.monotonic() + 10.0, lambda: all(of(i) for i in bad))

# Measured LATENCY_S before it is sent, on the system clock the node's ROS time is.
result["sent_2"] = time.monotonic()
wall = time.time() - LATENCY_S
stamp = Time_(sec=int(wall), nanosec=int((wall - int(wall)) * 1e9))
writer.write(SpeedBump_(header=Header_(stamp=stamp), id=2, **dict(field, height=0.016)))
pump(time.monotonic() + 15.0, lambda: len(of(2)) > 0)
pump(time.monotonic() + 1.0)

late = DataReader(dp, advice_topic, qos=advice_qos)
until = time.monotonic() + 5.0
while time.monotonic() < until and not result["late"]:
    result["late"] = [as_dict(s) for s in late.take(50)]
    time.sleep(0.02)

result["latency_s"] = LATENCY_S
result["node_exit"] = stop_node(node)
emit(result, 0)

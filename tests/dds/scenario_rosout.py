"""Rosout scenario, run inside a private network namespace by test_rosout.py: the node runs
with the ROS arguments given; a Cyclone DDS reader of /rosout (rcl_interfaces/msg/Log, transient
local; with ROSOUT_JOIN_AFTER_S, made that long after a first one) and a
Cyclone "perception" writer that sends one invalid detection (id 7, NaN height), which the node
rejects with a warning. Prints one JSON object: the /rosout records and the node's stderr.

    usage: scenario_rosout.py NODE_BINARY LOG_PATH [ROS_ARG ...]
Every wait is bounded; the node is stopped with SIGTERM at the end."""

import math
import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import emit, stop_node, DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, LOG_LEVEL, Log_, SpeedBump_, assert_in_private_netns, start_node  # noqa: E402

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

binary, log_path, ros_args = sys.argv[1], sys.argv[2], sys.argv[3:]
join_after_s = float(os.environ.get("ROSOUT_JOIN_AFTER_S", "0"))
result = {"rosout": [], "errors": []}


node = start_node(binary, ["-p", "node.log_directory:=", *ros_args], log_path)
reliable = Policy.Reliability.Reliable(duration(seconds=1))
dp = DomainParticipant(0)
# Transient local, as rqt_console and `ros2 topic echo /rosout` read it.
rosout_qos = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(1000))
rosout_topic = Topic(dp, "rt/rosout", Log_)
if join_after_s > 0:
    # A reader there from the start (a recorder: it acknowledges the records, so the node's
    # writer may drop all but its history depth at its next cleaning, every 6 s in RustDDS),
    # and the one read here joining later, as a console opened after the launch does. rcl's
    # writer keeps 1000 records for 10 s for such a late reader.
    recorder = DataReader(dp, rosout_topic, qos=rosout_qos)
    time.sleep(join_after_s)
rosout = DataReader(dp, rosout_topic, qos=rosout_qos)
# The node's input topic is relative: in its namespace, if one is remapped.
namespace = next((a.split(":=", 1)[1] for a in ros_args if a.startswith("__ns:=")), "")
writer = DataWriter(dp, Topic(dp, f"rt{namespace}/speed_bump", SpeedBump_),
                    qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10)))
try:
    wait_for_discovery(node, [writer], [rosout])
except DiscoveryError as e:
    result["errors"].append(str(e))
    node.send_signal(signal.SIGTERM)
    emit(result, 2)

writer.write(SpeedBump_(id=7, shape=0, height=math.nan, width=0.5, spacing=0.5, count=1, distance=80.0, ego_speed=10.0, confidence=0.9))
deadline = time.monotonic() + 10.0
while time.monotonic() < deadline and not any("rejected bump 7" in r["msg"] for r in result["rosout"]):
    for r in rosout.take(100):
        if isinstance(r, Log_):
            result["rosout"].append({"level": LOG_LEVEL.get(r.level, r.level), "name": r.name, "msg": r.msg,
                                     "stamp": r.stamp.sec + r.stamp.nanosec * 1e-9, "t": time.time()})
    time.sleep(0.02)
if not any("rejected bump 7" in r["msg"] for r in result["rosout"]):
    result["errors"].append("no /rosout record of the rejection within 10 s")
result["node_exit"] = stop_node(node)
emit(result, 0)

"""Graph scenario, run inside a private network namespace by test_graph.py: the node runs with
the ROS arguments given; a Cyclone DDS reader of ros_discovery_info
(rmw_dds_common/msg/ParticipantEntitiesInfo, the topic `ros2 node list` and `ros2 node info`
read, with the Gid of the distribution given: 16 bytes from Iron on, 24 in Humble) and
Cyclone's built-in readers of the DDS publications and subscriptions. Prints one JSON object:
the last ParticipantEntitiesInfo of each participant it could decode, and every publication
and subscription (GUID, participant, topic) as DDS discovery announced them.

    usage: scenario_graph.py NODE_BINARY LOG_PATH GID_BYTES [ROS_ARG ...]
Every wait is bounded; the node is stopped with SIGTERM at the end."""

import os
import sys
import time
from dataclasses import dataclass

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import emit, stop_node, CYCLONE_CONFIG, assert_in_private_netns, start_node  # noqa: E402

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import array, sequence, uint8  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

binary, log_path, gid_bytes, ros_args = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:]
result = {"infos": [], "publications": [], "subscriptions": [], "errors": []}


@dataclass
class Gid_(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, gid_bytes]


@dataclass
class NodeEntitiesInfo_(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str
    node_name: str
    reader_gid_seq: sequence[Gid_]
    writer_gid_seq: sequence[Gid_]


@dataclass
class ParticipantEntitiesInfo_(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid_
    node_entities_info_seq: sequence[NodeEntitiesInfo_]


def hex_of(gid):
    return bytes(gid.data).hex()


node = start_node(binary, ["-p", "node.log_directory:=", *ros_args], log_path)
dp = DomainParticipant(0)
# As rmw_dds_common reads it: reliable, transient local, the last sample of each writer.
info_reader = DataReader(dp, Topic(dp, "ros_discovery_info", ParticipantEntitiesInfo_),
                         qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)),
                                 Policy.Durability.TransientLocal, Policy.History.KeepLast(1)))
pubs = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
subs = BuiltinDataReader(dp, BuiltinTopicDcpsSubscription)
seen_pubs, seen_subs = {}, {}
infos = {}
# The node announces its entities as it creates them: wait for the last of them (the advice
# writer comes after the inputs and services) and then a little longer for the final info.
deadline = time.monotonic() + 20.0
settled_at = None
while time.monotonic() < deadline:
    if node.poll() is not None:
        result["errors"].append(f"node exited early with {node.returncode}")
        break
    for seen, reader in ((seen_pubs, pubs), (seen_subs, subs)):
        for s in reader.take(100):
            seen[s.key.hex] = {"guid": s.key.hex, "participant": s.participant_key.hex, "topic": s.topic_name,
                               "type": s.type_name}
    for info in info_reader.take(10):
        if isinstance(info, ParticipantEntitiesInfo_):
            infos[hex_of(info.gid)] = {
                "gid": hex_of(info.gid),
                "nodes": [{"namespace": n.node_namespace, "name": n.node_name,
                           "readers": sorted(hex_of(g) for g in n.reader_gid_seq),
                           "writers": sorted(hex_of(g) for g in n.writer_gid_seq)}
                          for n in info.node_entities_info_seq]}
    if settled_at is None and any(p["topic"].endswith("/speed_advisory") for p in seen_pubs.values()):
        settled_at = time.monotonic()
    if settled_at is not None and time.monotonic() - settled_at > 2.0:
        break
    time.sleep(0.05)
# No sample at all is for the test to judge (a reader of the other Gid gets none).
result["infos"] = list(infos.values())
result["publications"] = list(seen_pubs.values())
result["subscriptions"] = list(seen_subs.values())
result["node_exit"] = stop_node(node)
emit(result, 0)

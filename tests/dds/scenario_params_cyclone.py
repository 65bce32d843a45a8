"""Parameter services the rmw_cyclonedds way, run inside a private network namespace by
test_param_services.py: a Cyclone DDS client on the raw rq/.../rr/ topics, each request
and reply carrying rmw_cyclonedds's 16-byte header (client id, sequence number), gets a
parameter, sets it to a valid value, then to invalid ones, describes five names (four
parameters and an unknown one); it reads /parameter_events and
the advice for a field sent after the valid set. A second client, in a participant of its
own, creates its response reader only after its request is out (the node must hold the
response until it has matched that reader); a third writes 32 requests back to back, all of
which must be answered. Prints one JSON object with what it saw.

    usage: scenario_params_cyclone.py NODE_BINARY LOG_PATH
Every wait is bounded; the node is stopped with SIGTERM at the end (and dies with this
process in any case)."""

import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import (emit, call_service, stop_node, DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, PARAMETER_DOUBLE, PARAMETER_STRING, STATUS,  # noqa: E402
                    DescribeParametersReplyCyclone_, DescribeParametersRequestCyclone_, GetParametersReplyCyclone_, GetParametersRequestCyclone_, Parameter_,
                    ParameterEvent_, ParameterValue_, SetParametersReplyCyclone_,
                    SetParametersRequestCyclone_, SpeedAdvisory_, SpeedBump_,
                    assert_in_private_netns, start_node)

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

binary, log_path = sys.argv[1], sys.argv[2]
NAME = "node.road_speed_limit_mps"
START_LIMIT_MPS = 8.0
NEW_LIMIT_MPS = 5.0
# Described: a double with an open rule, a double and an integer with closed ones, a
# start-up-only string, and no parameter.
DESCRIBED = [NAME, "node.first_advice_budget_s", "node.warm_start_cache_size", "node.input_topic",
             "no.such_parameter"]
# The client's 64-bit id in every request header (rmw_cyclonedds uses its writer's instance
# handle); a reply must echo it with the request's sequence number.
CLIENT_ID = 0x0123456789ABCDEF
LATE_CLIENT_ID = 0x0FEDCBA987654321
# How long the late client waits between its request and creating its response reader: far
# longer than the node takes to answer, so a response sent at once is sent before the
# node can have matched the reader.
LATE_READER_DELAY_S = 0.5
result = {"calls": [], "events": [], "advisories": [], "errors": []}


def stop():
    result["node_exit"] = stop_node(node)


node = start_node(binary, [
    "-p", f"{NAME}:={START_LIMIT_MPS}",
    "-p", "node.optimisation_budget_s:=5.0",
    "-p", "optimiser.generations:=4",
    "-p", "node.provisional_period_s:=0.2",
], log_path)

reliable = Policy.Reliability.Reliable(duration(seconds=1))
volatile = Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10))
dp = DomainParticipant(0)


def service(name, request_type, reply_type):
    """The request writer and reply reader of /speed_advisor/NAME, rmw_cyclonedds's topics."""
    request = Topic(dp, f"rq/speed_advisor/{name}Request", request_type)
    reply = Topic(dp, f"rr/speed_advisor/{name}Reply", reply_type)
    return DataWriter(dp, request, qos=volatile), DataReader(dp, reply, qos=volatile)


get_w, get_r = service("get_parameters", GetParametersRequestCyclone_, GetParametersReplyCyclone_)
set_w, set_r = service("set_parameters", SetParametersRequestCyclone_, SetParametersReplyCyclone_)
describe_w, describe_r = service("describe_parameters", DescribeParametersRequestCyclone_,
                                 DescribeParametersReplyCyclone_)
events_r = DataReader(dp, Topic(dp, "rt/parameter_events", ParameterEvent_), qos=volatile)
bump_w = DataWriter(dp, Topic(dp, "rt/speed_bump", SpeedBump_), qos=volatile)
advice_r = DataReader(dp, Topic(dp, "rt/speed_advisory", SpeedAdvisory_),
                      qos=Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(50)))

try:
    wait_for_discovery(node, [get_w, set_w, describe_w, bump_w], [get_r, set_r, describe_r, events_r, advice_r],
                       what="the node's parameter services, parameter_events, speed_bump or speed_advisory")
except DiscoveryError as e:
    result["errors"].append(str(e))
    stop()
    emit(result, 2)

seq = 0


def value_of(v):
    return {"type": v.type, "double": v.double_value, "string": v.string_value}


def call(kind, writer, reader, request, timeout_s=5.0):
    """Sends one request with the next sequence number; the reply echoing its header, or None."""
    global seq
    seq += 1
    reply, others = call_service(writer, reader, request, CLIENT_ID, seq, timeout_s)
    entry = {"kind": kind, "seq": seq, "reply": reply, "other_replies": others}
    result["calls"].append(entry)
    if kind.startswith("get") and reply is not None:
        entry["reply"] = [value_of(v) for v in reply.values]
    elif kind.startswith("set") and reply is not None:
        entry["reply"] = [{"successful": x.successful, "reason": x.reason} for x in reply.results]
    elif kind.startswith("describe") and reply is not None:
        entry["reply"] = [{
            "name": d.name, "type": d.type, "description": d.description,
            "additional_constraints": d.additional_constraints, "read_only": d.read_only,
            "dynamic_typing": d.dynamic_typing,
            "floating_point_range": [[r.from_value, r.to_value, r.step] for r in d.floating_point_range],
            "integer_range": [[r.from_value, r.to_value, r.step] for r in d.integer_range],
        } for d in reply.descriptors]
    return entry["reply"]


def set_request(value):
    return SetParametersRequestCyclone_(parameters=[Parameter_(name=NAME, value=value)])


call("get_before", get_w, get_r, GetParametersRequestCyclone_(names=[NAME]))
call("set_valid", set_w, set_r, set_request(ParameterValue_(type=PARAMETER_DOUBLE, double_value=NEW_LIMIT_MPS)))
call("set_negative", set_w, set_r, set_request(ParameterValue_(type=PARAMETER_DOUBLE, double_value=-1.0)))
call("set_string", set_w, set_r, set_request(ParameterValue_(type=PARAMETER_STRING, string_value="fast")))
call("get_after", get_w, get_r, GetParametersRequestCyclone_(names=[NAME]))
call("describe", describe_w, describe_r, DescribeParametersRequestCyclone_(names=DESCRIBED))

# A burst: BURST requests written back to back, before any reply can have come (as clients
# that ask for several things at once do, or several clients at the same moment); every one
# must be answered. Its own client, whose writer and reader keep the whole burst, so that
# any loss is the node's.
BURST = 32
BURST_CLIENT_ID = 0x0AAAAAAAAAAAAAAA
deep = Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(2 * BURST))
burst_dp = DomainParticipant(0)
burst_w = DataWriter(burst_dp, Topic(burst_dp, "rq/speed_advisor/get_parametersRequest",
                                     GetParametersRequestCyclone_), qos=deep)
burst_r = DataReader(burst_dp, Topic(burst_dp, "rr/speed_advisor/get_parametersReply",
                                     GetParametersReplyCyclone_), qos=deep)
burst = {"seqs": list(range(1, BURST + 1)), "answered": [], "other_replies": []}
result["burst"] = burst
try:
    wait_for_discovery(node, [burst_w], [burst_r], what="the burst client's endpoints")
except DiscoveryError as e:
    result["errors"].append(str(e))
    stop()
    emit(result, 2)
for s in burst["seqs"]:
    burst_w.write(GetParametersRequestCyclone_(guid=BURST_CLIENT_ID, seq=s, names=[NAME]))
until = time.monotonic() + 5.0
while time.monotonic() < until and len(burst["answered"]) < BURST:
    for r in burst_r.take(BURST):
        if r.guid == BURST_CLIENT_ID and r.seq in burst["seqs"]:
            burst["answered"].append(r.seq)
        elif r.guid != CLIENT_ID:
            burst["other_replies"].append({"guid": r.guid, "seq": r.seq})
    time.sleep(0.01)

# The late client. Its participant is not the first client's, so the node cannot take the
# first client's response reader for its own.
late_dp = DomainParticipant(0)
late_w = DataWriter(late_dp, Topic(late_dp, "rq/speed_advisor/get_parametersRequest", GetParametersRequestCyclone_),
                    qos=volatile)
late = {"kind": "get_late_reader", "seq": 1, "reply": None, "other_replies": [], "after_reader_s": None}
result["calls"].append(late)
try:
    wait_for_discovery(node, [late_w], [], what="the late client's request writer")
except DiscoveryError as e:
    result["errors"].append(str(e))
    stop()
    emit(result, 2)
late_w.write(GetParametersRequestCyclone_(guid=LATE_CLIENT_ID, seq=1, names=[NAME]))
time.sleep(LATE_READER_DELAY_S)
late_r = DataReader(late_dp, Topic(late_dp, "rr/speed_advisor/get_parametersReply", GetParametersReplyCyclone_),
                    qos=volatile)
reader_at = time.monotonic()
while time.monotonic() < reader_at + 5.0 and late["reply"] is None:
    for r in late_r.take(10):
        if r.guid == LATE_CLIENT_ID and r.seq == 1:
            late["reply"] = [value_of(v) for v in r.values]
            late["after_reader_s"] = time.monotonic() - reader_at
        else:
            late["other_replies"].append({"guid": r.guid, "seq": r.seq})
    time.sleep(0.01)

until = time.monotonic() + 3.0
while time.monotonic() < until and not result["events"]:
    for e in events_r.take(10):
        result["events"].append({
            "node": e.node,
            "changed": [{"name": p.name, **value_of(p.value)} for p in e.changed_parameters],
            "new": [{"name": p.name, **value_of(p.value)} for p in e.new_parameters],
        })
    time.sleep(0.02)

# A field the node can cross faster than the new limit: its advice shows the limit in force.
bump_w.write(SpeedBump_(id=1, shape=0, height=0.015, width=0.5, spacing=0.5, ramp=0.0, count=6,
                        distance=40.0, ego_speed=12.0, confidence=0.9))
until = time.monotonic() + 15.0
while time.monotonic() < until and not any(a["bump_id"] == 1 for a in result["advisories"]):
    for a in advice_r.take(50):
        result["advisories"].append({"bump_id": a.bump_id, "status": STATUS.get(a.status, a.status),
                                     "speed": a.speed, "reason": a.reason})
    time.sleep(0.02)

stop()
emit(result, 0)

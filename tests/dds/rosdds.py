"""Cyclone DDS (Python) side of the interop tests: the ROS 2 types of speed_advisor_msgs as
IDL structs with ROS 2's DDS names, a loopback-only Cyclone configuration, and helpers to run
a script inside a private network namespace."""


import json
import os
import signal
import socket
import subprocess
import time
import sys
from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float32, float64, int32, int64, sequence, uint8, uint32, uint64

# Cyclone restricted to loopback (the only interface in the namespace), with multicast on it
# so that it finds RustDDS's multicast SPDP; peers at 127.0.0.1 as a unicast fallback.
CYCLONE_CONFIG = """<CycloneDDS><Domain id="any"><General>
<Interfaces><NetworkInterface name="lo" multicast="true"/></Interfaces>
<AllowMulticast>true</AllowMulticast></General>
<Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery>
</Domain></CycloneDDS>"""

# Inside the private namespace: loopback up with multicast, and a multicast route on it.
NETNS_SETUP = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo"


@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_ = field(default_factory=Time_)
    frame_id: str = ""


@dataclass
class Clock_(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time_ = field(default_factory=Time_)


@dataclass
class Log_(IdlStruct, typename="rcl_interfaces::msg::dds_::Log_"):
    stamp: Time_ = field(default_factory=Time_)
    level: uint8 = 0
    name: str = ""
    msg: str = ""
    file: str = ""
    function: str = ""
    line: uint32 = 0


# rcl_interfaces/msg/Log's levels.
LOG_LEVEL = {10: "DEBUG", 20: "INFO", 30: "WARN", 40: "ERROR", 50: "FATAL"}


@dataclass
class SpeedBump_(IdlStruct, typename="speed_advisor_msgs::msg::dds_::SpeedBump_"):
    header: Header_ = field(default_factory=Header_)
    id: uint32 = 0
    shape: uint8 = 0
    height: float64 = 0.0
    width: float64 = 0.0
    spacing: float64 = 0.0
    ramp: float64 = 0.0
    count: uint32 = 0
    distance: float64 = 0.0
    ego_speed: float64 = 0.0
    confidence: float32 = 0.0


@dataclass
class SpeedAdvisory_(IdlStruct, typename="speed_advisor_msgs::msg::dds_::SpeedAdvisory_"):
    header: Header_ = field(default_factory=Header_)
    bump_id: uint32 = 0
    status: uint8 = 0
    speed: float64 = 0.0
    damping_front: float64 = 0.0
    damping_rear: float64 = 0.0
    objective_mode: uint8 = 0
    objective: float64 = 0.0
    paper_objective: float64 = 0.0
    improvement: float64 = 0.0
    rms_body_displacement_m: float64 = 0.0
    rms_deflection_front_m: float64 = 0.0
    rms_deflection_rear_m: float64 = 0.0
    rms_tyre_load_front_n: float64 = 0.0
    rms_tyre_load_rear_n: float64 = 0.0
    rms_body_acceleration_mps2: float64 = 0.0
    wheel_lift: bool = False
    metrics_computed: bool = False
    worst_mtvv_mps2: float64 = 0.0
    worst_vdv_mps1_75: float64 = 0.0
    min_tyre_load_ratio: float64 = 0.0
    max_deflection_m: float64 = 0.0
    feasible: bool = False
    limited_by: uint8 = 0
    distance_to_bump: float64 = 0.0
    required_deceleration: float64 = 0.0
    generations: uint32 = 0
    evaluations: uint32 = 0
    compute_time: float64 = 0.0
    warm_started: bool = False
    reason: str = ""


@dataclass
class KeyValue_(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue_] = field(default_factory=list)


@dataclass
class DiagnosticArray_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header_ = field(default_factory=Header_)
    status: sequence[DiagnosticStatus_] = field(default_factory=list)


@dataclass
class ParameterValue_(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8 = 0
    bool_value: bool = False
    integer_value: int64 = 0
    double_value: float64 = 0.0
    string_value: str = ""
    byte_array_value: sequence[uint8] = field(default_factory=list)
    bool_array_value: sequence[bool] = field(default_factory=list)
    integer_array_value: sequence[int64] = field(default_factory=list)
    double_array_value: sequence[float64] = field(default_factory=list)
    string_array_value: sequence[str] = field(default_factory=list)


# rcl_interfaces ParameterType values.
PARAMETER_BOOL = 1
PARAMETER_DOUBLE = 3
PARAMETER_STRING = 4


@dataclass
class Parameter_(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str = ""
    value: ParameterValue_ = field(default_factory=ParameterValue_)


@dataclass
class FloatingPointRange_(IdlStruct, typename="rcl_interfaces::msg::dds_::FloatingPointRange_"):
    from_value: float64 = 0.0
    to_value: float64 = 0.0
    step: float64 = 0.0


@dataclass
class IntegerRange_(IdlStruct, typename="rcl_interfaces::msg::dds_::IntegerRange_"):
    from_value: int64 = 0
    to_value: int64 = 0
    step: uint64 = 0


@dataclass
class ParameterDescriptor_(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterDescriptor_"):
    name: str = ""
    type: uint8 = 0
    description: str = ""
    additional_constraints: str = ""
    read_only: bool = False
    dynamic_typing: bool = False
    floating_point_range: sequence[FloatingPointRange_, 1] = field(default_factory=list)
    integer_range: sequence[IntegerRange_, 1] = field(default_factory=list)


@dataclass
class SetParametersResult_(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool = False
    reason: str = ""


@dataclass
class ParameterEvent_(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterEvent_"):
    stamp: Time_ = field(default_factory=Time_)
    node: str = ""
    new_parameters: sequence[Parameter_] = field(default_factory=list)
    changed_parameters: sequence[Parameter_] = field(default_factory=list)
    deleted_parameters: sequence[Parameter_] = field(default_factory=list)


# Service requests and replies the rmw_cyclonedds way: its 16-byte header (the client's
# 64-bit id and the request's sequence number, echoed in the reply) before the ROS fields,
# under the plain ROS 2 type names, on rq/<service>Request and rr/<service>Reply.
@dataclass
class GetParametersRequestCyclone_(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
    guid: uint64 = 0
    seq: int64 = 0
    names: sequence[str] = field(default_factory=list)


@dataclass
class GetParametersReplyCyclone_(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"):
    guid: uint64 = 0
    seq: int64 = 0
    values: sequence[ParameterValue_] = field(default_factory=list)


@dataclass
class DescribeParametersRequestCyclone_(IdlStruct, typename="rcl_interfaces::srv::dds_::DescribeParameters_Request_"):
    guid: uint64 = 0
    seq: int64 = 0
    names: sequence[str] = field(default_factory=list)


@dataclass
class DescribeParametersReplyCyclone_(IdlStruct, typename="rcl_interfaces::srv::dds_::DescribeParameters_Response_"):
    guid: uint64 = 0
    seq: int64 = 0
    descriptors: sequence[ParameterDescriptor_] = field(default_factory=list)


@dataclass
class SetParametersRequestCyclone_(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Request_"):
    guid: uint64 = 0
    seq: int64 = 0
    parameters: sequence[Parameter_] = field(default_factory=list)


@dataclass
class SetParametersReplyCyclone_(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Response_"):
    guid: uint64 = 0
    seq: int64 = 0
    results: sequence[SetParametersResult_] = field(default_factory=list)


# Autoware's topics for an external velocity limit and its clear command.
LIMIT_TOPIC = "/planning/scenario_planning/max_velocity_candidates"
CLEAR_TOPIC = "/planning/scenario_planning/clear_velocity_limit"


# autoware_internal_planning_msgs, as in autowarefoundation/autoware_internal_msgs.
@dataclass
class VelocityLimitConstraints_(IdlStruct, typename="autoware_internal_planning_msgs::msg::dds_::VelocityLimitConstraints_"):
    max_acceleration: float32 = 0.0
    min_acceleration: float32 = 0.0
    max_jerk: float32 = 0.0
    min_jerk: float32 = 0.0


@dataclass
class VelocityLimit_(IdlStruct, typename="autoware_internal_planning_msgs::msg::dds_::VelocityLimit_"):
    stamp: Time_ = field(default_factory=Time_)
    max_velocity: float32 = 0.0
    use_constraints: bool = False
    constraints: VelocityLimitConstraints_ = field(default_factory=VelocityLimitConstraints_)
    sender: str = ""


@dataclass
class VelocityLimitClearCommand_(IdlStruct, typename="autoware_internal_planning_msgs::msg::dds_::VelocityLimitClearCommand_"):
    stamp: Time_ = field(default_factory=Time_)
    command: bool = False
    sender: str = ""


STATUS = {0: "OPTIMAL", 1: "PROVISIONAL", 2: "FALLBACK", 3: "REJECTED"}


def in_netns(argv: list[str], timeout_s: float, env: dict | None = None) -> subprocess.CompletedProcess:
    """Runs argv inside a new private network namespace (loopback only), bounded in time."""
    script = NETNS_SETUP + ' && exec "$@"'
    return subprocess.run(
        ["unshare", "-n", "sh", "-c", script, "netns", *argv],
        capture_output=True, text=True, timeout=timeout_s, env=env,
    )


def emit(result: dict, code: int = 0):
    """Prints a scenario's result as one JSON line (the last line, which run_scenario reads)
    and exits with `code`."""
    print(json.dumps(result))
    sys.exit(code)


def stop_node(node: subprocess.Popen, timeout_s: float = 10.0):
    """Stops the node with SIGTERM; returns its exit code, or (after killing it) a text saying
    that it did not stop within timeout_s."""
    node.send_signal(signal.SIGTERM)
    try:
        return node.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        node.kill()
        return f"did not stop within {timeout_s:g} s of SIGTERM"


def run_scenario(argv: list[str], log, timeout_s: float) -> dict:
    """Runs the scenario script argv (its path first) with this interpreter in a private network
    namespace and returns the JSON result it printed last, with the node's log as "node_log".
    Fails if the scenario printed nothing or reported errors, quoting the node's log."""
    proc = in_netns([sys.executable, *argv], timeout_s=timeout_s)
    node_log = log.read_text() if log.exists() else ""
    assert proc.stdout.strip(), f"scenario printed nothing; stderr:\n{proc.stderr[-3000:]}\nnode log:\n{node_log[-3000:]}"
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not result["errors"], f"{result['errors']}\nnode log:\n{node_log[-3000:]}"
    result["node_log"] = node_log
    return result


def assert_in_private_netns() -> None:
    """Refuses to run DDS traffic unless only the loopback interface exists."""
    # if_nameindex asks the kernel for this process's namespace (/sys/class/net may show the
    # host's, as sysfs is not remounted by unshare).
    names = [name for _, name in socket.if_nameindex()]
    if names != ["lo"]:
        sys.exit(f"refusing to run DDS outside a private network namespace (interfaces: {names})")


def _die_with_parent() -> None:
    # The node must not outlive the script that started it (it would keep the namespace).
    import ctypes
    import signal
    PR_SET_PDEATHSIG = 1
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class DiscoveryError(Exception):
    """The node's endpoints did not match ours in time, or the node exited first."""


def wait_for_discovery(node: subprocess.Popen, writers=(), readers=(), timeout_s: float = 15.0,
                       what: str = "the node's endpoints") -> float:
    """Waits, bounded in time, until every writer and reader has matched the node; returns the
    seconds it took. Raises DiscoveryError (with a reason) on timeout or if the node exits."""
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        if (all(w.get_publication_matched_status().current_count > 0 for w in writers)
                and all(r.get_subscription_matched_status().current_count > 0 for r in readers)):
            return time.monotonic() - start
        if node.poll() is not None:
            raise DiscoveryError(f"node exited early with {node.returncode}")
        time.sleep(0.05)
    raise DiscoveryError(f"DDS discovery failed: {what} did not match within {timeout_s:g} s")


def call_service(writer, reader, request, client_id: int, seq: int, timeout_s: float = 5.0):
    """Sends `request` (a request of the rmw_cyclonedds form: `guid`, `seq`, then the ROS
    fields) with the header (client_id, seq) and waits, bounded in time, for the reply that
    echoes it. Returns (that reply or None, the headers of the other replies taken meanwhile)."""
    request.guid, request.seq = client_id, seq
    writer.write(request)
    others = []
    until = time.monotonic() + timeout_s
    while time.monotonic() < until:
        for r in reader.take(10):
            if r.guid == client_id and r.seq == seq:
                return r, others
            others.append({"guid": r.guid, "seq": r.seq})
        time.sleep(0.01)
    return None, others


def start_node(binary: str, ros_args: list[str], log_path: str) -> subprocess.Popen:
    """Starts the node; it gets SIGTERM if this process dies."""
    argv = [binary, "run"] + (["--ros-args", *ros_args] if ros_args else [])
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=open(log_path, "w"), preexec_fn=_die_with_parent)

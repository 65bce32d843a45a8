"""Cyclone DDS (Python) side of the interop tests: the ROS 2 types of speed_advisor_msgs as
IDL structs with ROS 2's DDS names, a loopback-only Cyclone configuration, and helpers to run
a script inside a private network namespace."""


import os
import socket
import subprocess
import sys
from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float32, float64, uint8, uint32, int32, sequence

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
    objective: float64 = 0.0
    improvement: float64 = 0.0
    rms_body_displacement_m: float64 = 0.0
    rms_deflection_front_m: float64 = 0.0
    rms_deflection_rear_m: float64 = 0.0
    rms_tyre_load_front_n: float64 = 0.0
    rms_tyre_load_rear_n: float64 = 0.0
    rms_body_acceleration_mps2: float64 = 0.0
    wheel_lift: bool = False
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


STATUS = {0: "OPTIMAL", 1: "PROVISIONAL", 2: "FALLBACK", 3: "REJECTED"}


def in_netns(argv: list[str], timeout_s: float, env: dict | None = None) -> subprocess.CompletedProcess:
    """Runs argv inside a new private network namespace (loopback only), bounded in time."""
    script = NETNS_SETUP + ' && exec "$@"'
    return subprocess.run(
        ["unshare", "-n", "sh", "-c", script, "netns", *argv],
        capture_output=True, text=True, timeout=timeout_s, env=env,
    )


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


def start_node(binary: str, ros_args: list[str], log_path: str) -> subprocess.Popen:
    """Starts the node; it gets SIGTERM if this process dies."""
    argv = [binary, "run"] + (["--ros-args", *ros_args] if ros_args else [])
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=open(log_path, "w"), preexec_fn=_die_with_parent)

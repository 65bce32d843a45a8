"""Latency of the node over DDS: from a SpeedBump being written by a Cyclone DDS writer to the
first SpeedAdvisory for it being received by a Cyclone reader, inside a private network
namespace (loopback only). Cold: warm-start cache off (node.warm_start_cache_size:=0), so
every bump starts from a random population; warm: the cache on and primed with one solved
field; both with the worker idle when a bump arrives (each bump's refinement is cut at 0.6 of
the period). Warm, busy: refinement of the earlier bumps never ends, so every new bump
arrives while a generation of another one is under way. Bumps are six-bump trapezoid fields
with heights spread over 1.2-1.8 cm. Compute: the node's own time for that first advice (its
compute_time field). The reader waits on a WaitSet (woken when data arrives, as a ROS 2
executor is), not by polling. A second table splits each latency at the node's run log (MCAP, read
with the mcap reader): inbound, from the write to the node logging the SpeedBump; node, from
there to it logging the advisory; outbound, from there to this reader taking it.

    usage: .venv/bin/python bench/dds_latency.py [--bumps N] [--bin PATH]
Re-runs itself under `unshare -n` when started outside a private namespace. Prints a
markdown table (ms) for BENCHMARKS.md."""

import argparse
import glob
import os
import shutil
import signal
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests", "dds"))
from rosdds import DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, NETNS_SETUP, STATUS, SpeedAdvisory_, SpeedBump_, start_node  # noqa: E402
import socket  # noqa: E402
import tempfile  # noqa: E402

parser = argparse.ArgumentParser()
parser.add_argument("--bumps", type=int, default=40)
parser.add_argument("--bin", default=os.path.join(HERE, "..", "target", "release", "speed-advisor"))
parser.add_argument("--period", type=float, default=1.0, help="seconds between bumps")
args = parser.parse_args()

if [n for _, n in socket.if_nameindex()] != ["lo"]:
    cmd = ["unshare", "-n", "sh", "-c", NETNS_SETUP + ' && exec "$@"', "netns", sys.executable, *sys.argv]
    sys.exit(subprocess.run(cmd, timeout=600).returncode)

os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG
from cyclonedds.core import InstanceState, Policy, Qos, ReadCondition, SampleState, ViewState, WaitSet  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


def percentile(xs, q):
    xs = sorted(xs)
    k = (len(xs) - 1) * q
    lo, hi = int(k), min(int(k) + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def field(bump_id, height):
    return SpeedBump_(id=bump_id, shape=0, height=height, width=0.5, spacing=0.5, count=6,
                      distance=60.0, ego_speed=12.0, confidence=0.9)


def measure(mode):
    extra = ["-p", "node.warm_start_cache_size:=0"] if mode == "cold" else []
    # Idle: each bump's refinement ends before the next bump; busy: refinement of earlier
    # bumps goes on (it never ends within the run), so a new bump waits for the generation
    # under way before its own start.
    budget_s = 600.0 if mode == "warm, busy" else args.period * 0.6
    log_dir = tempfile.mkdtemp(prefix="latency_log_")
    node = start_node(args.bin, ["-p", f"node.optimisation_budget_s:={budget_s}", "-p", f"node.log_directory:={log_dir}", *extra],
                      f"/tmp/latency_{mode.replace(', ', '_')}.log")
    try:
        dp = DomainParticipant(0)
        rel = Policy.Reliability.Reliable(duration(seconds=1))
        writer = DataWriter(dp, Topic(dp, "rt/speed_bump", SpeedBump_), qos=Qos(rel, Policy.Durability.Volatile, Policy.History.KeepLast(10)))
        reader = DataReader(dp, Topic(dp, "rt/speed_advisory", SpeedAdvisory_), qos=Qos(rel, Policy.Durability.TransientLocal, Policy.History.KeepLast(100)))
        try:
            wait_for_discovery(node, [writer], [reader])
        except DiscoveryError as e:
            sys.exit(str(e))
        if mode.startswith("warm"):
            # Prime the cache with one solved field, as a vehicle that has crossed bumps has.
            writer.write(field(1000, 0.015))
            time.sleep(args.period * 1.5)
            reader.take(100)
        # Woken by the data's arrival, as a ROS 2 executor's wait set is: no polling delay.
        waitset = WaitSet(dp)
        waitset.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
        latencies, computes, statuses, warm = [], [], {}, 0
        wall_ns = {}  # bump id -> (written, first advisory taken), Unix time as the node logs it
        for i in range(args.bumps):
            height = 0.012 + 0.006 * (i % 7) / 6
            sent, sent_ns = time.monotonic(), time.time_ns()
            writer.write(field(i, height))
            first = None
            while time.monotonic() < sent + 5.0 and first is None:
                for s in reader.take(100):
                    if s.bump_id == i and first is None:
                        first = (time.monotonic() - sent, s)
                        wall_ns[i] = (sent_ns, time.time_ns())
                if first is None:
                    waitset.wait(duration(milliseconds=100))
            if first is None:
                sys.exit(f"{mode}: no advisory for bump {i} within 5 s")
            latencies.append(first[0] * 1e3)
            computes.append(first[1].compute_time * 1e3)
            name = STATUS[first[1].status]
            statuses[name] = statuses.get(name, 0) + 1
            warm += bool(first[1].warm_started)
            time.sleep(max(0.0, sent + args.period - time.monotonic()))
    finally:
        node.send_signal(signal.SIGTERM)
        node.wait(timeout=10)
    parts = split(log_dir, wall_ns)
    shutil.rmtree(log_dir, ignore_errors=True)
    return latencies, computes, statuses, warm, parts


def split(log_dir, wall_ns):
    """Inbound, node and outbound times (ms) of each measured bump, from the node's run log."""
    from mcap_ros2.reader import read_ros2_messages
    logged_bump, logged_advice = {}, {}
    for path in sorted(glob.glob(os.path.join(log_dir, "*", "*.mcap"))):
        for m in read_ros2_messages(path, topics=["/speed_bump", "/speed_advisory"]):
            if m.channel.topic == "/speed_bump":
                logged_bump.setdefault(m.ros_msg.id, m.log_time_ns)
            else:
                logged_advice.setdefault(m.ros_msg.bump_id, m.log_time_ns)
    parts = {"inbound": [], "node": [], "outbound": []}
    for i, (written, taken) in wall_ns.items():
        if i in logged_bump and i in logged_advice:
            parts["inbound"].append((logged_bump[i] - written) / 1e6)
            parts["node"].append((logged_advice[i] - logged_bump[i]) / 1e6)
            parts["outbound"].append((taken - logged_advice[i]) / 1e6)
    return parts


rows, split_rows = [], []
for mode in ("cold", "warm", "warm, busy"):
    lat, comp, statuses, warm, parts = measure(mode)
    split_rows.append(f"| {mode} | {len(parts['node'])} | " + " | ".join(
        f"{percentile(xs, 0.5):.1f} / {percentile(xs, 0.99):.1f}" if xs else "-" for xs in parts.values()) + " |")
    rows.append(f"| {mode} | {len(lat)} | {percentile(lat, 0.5):.1f} | {percentile(lat, 0.99):.1f} | {max(lat):.1f} | "
                f"{percentile(comp, 0.5):.1f} | {percentile(comp, 0.99):.1f} | "
                f"{', '.join(f'{k} {v}' for k, v in sorted(statuses.items()))} | {warm} |")
print("| start | bumps | p50 (ms) | p99 (ms) | max (ms) | compute p50 (ms) | compute p99 (ms) | first status | warm-started |")
print("|---|---|---|---|---|---|---|---|---|")
print("\n".join(rows))
print()
print("| start | bumps | inbound p50 / p99 (ms) | node p50 / p99 (ms) | outbound p50 / p99 (ms) |")
print("|---|---|---|---|---|")
print("\n".join(split_rows))

"""Latency of the node over DDS: from a SpeedBump being written by a Cyclone DDS writer to the
first SpeedAdvisory for it being received by a Cyclone reader, inside a private network
namespace (loopback only). Cold: warm-start cache off (node.warm_start_cache_size:=0), so
every bump starts from a random population; warm: the cache on and primed with one solved
field; both with the worker idle when a bump arrives (each bump's refinement is cut at 0.6 of
the period). Warm, busy: refinement of the earlier bumps never ends, so every new bump
arrives while a generation of another one is under way. Bumps are six-bump trapezoid fields with heights spread over 1.2-1.8 cm.

    usage: .venv/bin/python bench/dds_latency.py [--bumps N] [--bin PATH]
Re-runs itself under `unshare -n` when started outside a private namespace. Prints a
markdown table (ms) for BENCHMARKS.md."""

import argparse
import os
import signal
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests", "dds"))
from rosdds import DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, NETNS_SETUP, STATUS, SpeedAdvisory_, SpeedBump_, start_node  # noqa: E402
import socket  # noqa: E402

parser = argparse.ArgumentParser()
parser.add_argument("--bumps", type=int, default=40)
parser.add_argument("--bin", default=os.path.join(HERE, "..", "target", "release", "speed-advisor"))
parser.add_argument("--period", type=float, default=1.0, help="seconds between bumps")
args = parser.parse_args()

if [n for _, n in socket.if_nameindex()] != ["lo"]:
    cmd = ["unshare", "-n", "sh", "-c", NETNS_SETUP + ' && exec "$@"', "netns", sys.executable, *sys.argv]
    sys.exit(subprocess.run(cmd, timeout=600).returncode)

os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG
from cyclonedds.core import Policy, Qos  # noqa: E402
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
    node = start_node(args.bin, ["-p", f"node.optimisation_budget_s:={budget_s}", *extra], f"/tmp/latency_{mode.replace(', ', '_')}.log")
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
        latencies, statuses, warm = [], {}, 0
        for i in range(args.bumps):
            height = 0.012 + 0.006 * (i % 7) / 6
            sent = time.monotonic()
            writer.write(field(i, height))
            first = None
            while time.monotonic() < sent + 5.0 and first is None:
                for s in reader.take(100):
                    if s.bump_id == i and first is None:
                        first = (time.monotonic() - sent, s)
                time.sleep(0.0005)
            if first is None:
                sys.exit(f"{mode}: no advisory for bump {i} within 5 s")
            latencies.append(first[0] * 1e3)
            name = STATUS[first[1].status]
            statuses[name] = statuses.get(name, 0) + 1
            warm += bool(first[1].warm_started)
            time.sleep(max(0.0, sent + args.period - time.monotonic()))
        return latencies, statuses, warm
    finally:
        node.send_signal(signal.SIGTERM)
        node.wait(timeout=10)


rows = []
for mode in ("cold", "warm", "warm, busy"):
    lat, statuses, warm = measure(mode)
    rows.append(f"| {mode} | {len(lat)} | {percentile(lat, 0.5):.1f} | {percentile(lat, 0.99):.1f} | {max(lat):.1f} | "
                f"{', '.join(f'{k} {v}' for k, v in sorted(statuses.items()))} | {warm} |")
print("| start | bumps | p50 (ms) | p99 (ms) | max (ms) | first status | warm-started |")
print("|---|---|---|---|---|---|---|")
print("\n".join(rows))

"""Fault and load scenarios, run inside a private network namespace by test_faults.py. Prints
one JSON object with what it saw.

    usage: scenario_faults.py NODE_BINARY LOG_PATH malformed LOG_DIR
           scenario_faults.py NODE_BINARY LOG_PATH soak LOG_DIR RATE_HZ DURATION_S
           scenario_faults.py NODE_BINARY LOG_PATH restart LOG_DIR

malformed: Cyclone writers with the right topic and type name but a wrong layout (too short,
  strings where numbers belong) send garbage; then a valid detection must still get advice.
  LOG_DIR is given unwritable (a path under a regular file): advice goes on, /diagnostics says
  ERROR for the run log.
soak: detections across 100 bump ids at RATE_HZ for DURATION_S; then a new bump must still be
  answered, the node's RSS is sampled from /proc, and the node's own received counter (from
  /diagnostics) is reported for comparison with its run log.
restart: a bump solved, the node killed with SIGKILL, restarted on the same LOG_DIR; a similar
  bump must be warm-started from the killed run's log.
Every wait is bounded; the node is stopped with SIGTERM at the end."""

import os
import random
import signal
import sys
import time
from dataclasses import dataclass

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import (emit, DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, STATUS, DiagnosticArray_, Header_, SpeedAdvisory_, SpeedBump_,
                    assert_in_private_netns, start_node)

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import uint32  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

binary, log_path, mode, log_dir = sys.argv[1:5]
result = {"mode": mode, "advisories": [], "diagnostics": [], "errors": [], "rss_kb": []}
TYPE = "speed_advisor_msgs::msg::dds_::SpeedBump_"


@dataclass
class ShortBump_(IdlStruct, typename=TYPE):
    """Right type name, wrong layout: the header and id only (a truncated SpeedBump)."""
    header: Header_
    id: uint32 = 0


@dataclass
class StringBump_(IdlStruct, typename=TYPE):
    """Right type name, wrong layout: a string whose length field lands on the numbers."""
    junk: str = ""


args = ["-p", "node.diagnostics_period_s:=0.5", "-p", f"node.log_directory:={log_dir}",
        "-p", "optimiser.population:=10", "-p", "optimiser.generations:=3", "-p", "node.max_tracks:=128"]
node = start_node(binary, args, log_path)

reliable = Policy.Reliability.Reliable(duration(seconds=1))
dp = DomainParticipant(0)
bump_topic = Topic(dp, "rt/speed_bump", SpeedBump_)
writer = DataWriter(dp, bump_topic, qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepAll))
reader = DataReader(dp, Topic(dp, "rt/speed_advisory", SpeedAdvisory_),
                    qos=Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(200)))
diag_reader = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray_),
                         qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10)))


def wait_match(w, what, timeout_s=15.0):
    try:
        wait_for_discovery(node, [w], timeout_s=timeout_s, what=what)
    except DiscoveryError as e:
        result["errors"].append(str(e))
        node.send_signal(signal.SIGTERM)
        emit(result, 2)


def pump(until, stop=lambda: False):
    while time.monotonic() < until and not stop():
        take()
        time.sleep(0.01)


def take():
    for s in reader.take(200):
        result["advisories"].append({"bump_id": s.bump_id, "status": STATUS.get(s.status, s.status),
                                     "speed": s.speed, "reason": s.reason, "warm_started": s.warm_started, "t": time.monotonic()})
    for d in diag_reader.take(10):
        for st in d.status:
            result["diagnostics"].append({"name": st.name, "level": st.level, "message": st.message,
                                          "values": {kv.key: kv.value for kv in st.values}, "t": time.monotonic()})


def rss_kb():
    try:
        with open(f"/proc/{node.pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None


def of(bump_id):
    return [a for a in result["advisories"] if a["bump_id"] == bump_id]


field = dict(shape=0, height=0.015, width=0.5, spacing=0.5, ramp=0.0, count=3, distance=40.0, ego_speed=12.0, confidence=0.9)
wait_match(writer, "the SpeedBump writer")

if mode == "malformed":
    bad_dps = []
    for kind, sample in (("short", ShortBump_(header=Header_(), id=77)), ("string", StringBump_(junk="x" * 40))):
        bdp = DomainParticipant(0)
        bad_dps.append(bdp)
        bw = DataWriter(bdp, Topic(bdp, "rt/speed_bump", type(sample)), qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepAll))
        wait_match(bw, f"the {kind} writer")
        for _ in range(10):
            bw.write(sample)
            time.sleep(0.01)
    result["malformed_sent"] = 20
    pump(time.monotonic() + 1.0)
    result["alive_after_malformed"] = node.poll() is None
    writer.write(SpeedBump_(id=1, **field))
    pump(time.monotonic() + 10.0, lambda: bool(of(1)))
    # Diagnostics after the fault: the run log's entry.
    pump(time.monotonic() + 1.5)
elif mode == "soak":
    rate, seconds = float(sys.argv[5]), float(sys.argv[6])
    result["rss_kb"].append(rss_kb())
    sent = 0
    t0 = time.monotonic()
    next_rss = t0 + 1.0
    while True:
        now = time.monotonic()
        if now - t0 >= seconds:
            break
        due = int((now - t0) * rate) + 1
        while sent < due:
            bump_id = sent % 100
            # Noisy estimates under the re-target tolerance: the same fields, re-detected.
            writer.write(SpeedBump_(id=1000 + bump_id, **dict(field, height=0.015 * (1 + 0.01 * random.uniform(-1, 1)),
                                                             distance=max(0.0, 40.0 - (now - t0)))))
            sent += 1
        if now >= next_rss:
            result["rss_kb"].append(rss_kb())
            next_rss += 1.0
        take()
        time.sleep(0.002)
    result["sent"] = sent
    result["soak_s"] = time.monotonic() - t0
    result["rss_kb"].append(rss_kb())
    # A new bump after the load: answered (any advice) within 1 s.
    result["sent_new"] = time.monotonic()
    writer.write(SpeedBump_(id=9999, **dict(field, height=0.02)))
    pump(time.monotonic() + 5.0, lambda: bool(of(9999)))
    # Let two diagnostics periods pass with no input, so the last report counts every sample.
    pump(time.monotonic() + 1.5)
    result["rss_kb"].append(rss_kb())

elif mode == "restart":
    writer.write(SpeedBump_(id=1, **field))
    pump(time.monotonic() + 20.0, lambda: any(a["status"] == "OPTIMAL" for a in of(1)))
    # Past the chunk flush interval (1 s), so the solution is on disk; then kill -9.
    pump(time.monotonic() + 1.5)
    result["solved_before_kill"] = any(a["status"] == "OPTIMAL" for a in of(1))
    node.kill()
    node.wait(timeout=10)
    node = start_node(binary, args, log_path + ".2")
    wait_match(writer, "the SpeedBump writer (after the restart)")
    writer.write(SpeedBump_(id=2, **dict(field, height=0.016)))
    pump(time.monotonic() + 15.0, lambda: bool(of(2)))
    with open(log_path + ".2") as f:
        result["restart_log"] = f.read()[-3000:]

result["alive"] = node.poll() is None
node.send_signal(signal.SIGTERM)
try:
    result["node_exit"] = node.wait(timeout=15)
except Exception:
    node.kill()
    result["node_exit"] = "did not stop within 15 s of SIGTERM"
emit(result, 0)

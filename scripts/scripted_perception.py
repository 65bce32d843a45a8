"""Scripted perception for the bundled bags (bags/): inside a private network namespace, starts
the real node with a run log, publishes a scripted SpeedBump stream to it with Cyclone DDS at
10 Hz, waits until every valid field has its OPTIMAL advice, stops the node with SIGTERM and
copies the node's run log to OUT.

    usage: scripted_perception.py NODE_BINARY SHAPE OUT.mcap WORKDIR
SHAPE: trapezoid | half_sine | rectangular. The stream is a highway exit ramp: the car
brakes from 20 m/s at 2 m/s^2 towards a bump field (id 1) detected every 100 ms with noisy
h/w estimates (noise shrinking as it gets closer), lost for 1.5 s and re-detected; one
invalid detection (id 90, NaN height); a second field (id 2) further on. Deterministic stream
(seeded noise); every wait bounded."""

import json
import math
import os
import random
import shutil
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "dds"))
from rosdds import DiscoveryError, wait_for_discovery, CYCLONE_CONFIG, STATUS, SpeedAdvisory_, SpeedBump_, Header_, Time_, assert_in_private_netns, start_node  # noqa: E402

assert_in_private_netns()
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

# Parameters of the recorded runs: a 60 km/h exit ramp and a small optimiser, so that a replay
# of a bag takes seconds.
NODE_PARAMS = [
    "node.road_speed_limit_mps:=16.67",
    "optimiser.population:=16",
    "optimiser.generations:=8",
    "optimiser.clones:=4",
    "node.provisional_period_s:=0.2",
    "node.diagnostics_period_s:=1.0",
]

FIELDS = {
    # shape code, true h, w, spacing, ramp, count. Road furniture that the default comfort
    # limits let a car cross at a plausible speed (feasible OPTIMAL advice, about 30-35 km/h
    # for the first two, field 2 at 1.2 h too): a speed table (7.5 cm, 6 m with 1.5 m
    # ramps), a pair of round-top humps (6 cm, 3.7 m long, 15 m apart) and six small blocks
    # (2 cm, 0.3 m long, 1.2 m apart).
    "trapezoid": (0, 0.075, 6.0, 10.0, 1.5, 1),
    "half_sine": (1, 0.06, 3.7, 15.0, 0.0, 2),
    "rectangular": (2, 0.02, 0.3, 1.2, 0.0, 6),
}
RATE_HZ = 10.0


def stream(shape):
    """[(t_s, SpeedBump_ kwargs)] of the scenario, in time order."""
    code, h, w, d, r, n = FIELDS[shape]
    rng = random.Random(f"exit-ramp-{shape}")
    out = []
    for k in range(int(5.5 * RATE_HZ) + 1):
        t = k / RATE_HZ
        ego = 20.0 - 2.0 * t
        travelled = 20.0 * t - t * t
        base = dict(shape=code, spacing=d, ramp=r, count=n, ego_speed=ego, confidence=0.8)
        # Field 1: 100 m ahead at t = 0; lost from 3.0 s to 4.5 s (occluded), then seen again.
        if t < 3.0 - 1e-9 or t >= 4.5 - 1e-9:
            dist = 100.0 - travelled
            sigma = 0.005 + 0.015 * min(dist, 100.0) / 100.0
            out.append((t, dict(base, id=1, distance=dist, height=h * (1 + rng.gauss(0, sigma)), width=w * (1 + rng.gauss(0, sigma)))))
        # Field 2: appears at 4.0 s, 160 m ahead of the start, a little higher.
        if t >= 4.0 - 1e-9:
            dist = 160.0 - travelled
            sigma = 0.005 + 0.015 * min(dist, 100.0) / 100.0
            out.append((t, dict(base, id=2, distance=dist, height=1.2 * h * (1 + rng.gauss(0, sigma)), width=w * (1 + rng.gauss(0, sigma)), confidence=0.6)))
        # One invalid detection.
        if k == 15:
            out.append((t, dict(base, id=90, distance=50.0, height=float("nan"), width=w)))
    return out


def main():
    binary, shape, out_path, workdir = sys.argv[1], sys.argv[2], Path(sys.argv[3]), Path(sys.argv[4])
    run_log_dir = workdir / "runlog"
    log_path = workdir / "node.log"
    node = start_node(binary, [a for p in NODE_PARAMS for a in ("-p", p)] + ["-p", f"node.log_directory:={run_log_dir}"], str(log_path))
    reliable = Policy.Reliability.Reliable(duration(seconds=1))
    dp = DomainParticipant(0)
    writer = DataWriter(dp, Topic(dp, "rt/speed_bump", SpeedBump_), qos=Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10)))
    reader = DataReader(dp, Topic(dp, "rt/speed_advisory", SpeedAdvisory_), qos=Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(100)))
    seen = []

    def pump():
        for s in reader.take(100):
            seen.append((time.monotonic(), s.bump_id, STATUS.get(s.status, s.status)))

    try:
        wait_for_discovery(node, [writer], [reader], timeout_s=20.0)
    except DiscoveryError as e:
        node.send_signal(signal.SIGTERM)
        sys.exit(f"{e}; log {log_path}")
    time.sleep(0.5)

    events = stream(shape)
    t0 = time.monotonic()
    last_sent = {}
    for t, kw in events:
        while time.monotonic() < t0 + t:
            pump()
            time.sleep(0.002)
        now = time.time()
        stamp = Time_(sec=int(now), nanosec=int((now - int(now)) * 1e9))
        writer.write(SpeedBump_(header=Header_(stamp=stamp, frame_id="base_link"), **kw))
        last_sent[kw["id"]] = time.monotonic()

    # Every valid field OPTIMAL, then 1.5 s without advice (an unchanged estimate gets none).
    valid = [i for i in last_sent if i != 90]
    end = time.monotonic()
    deadline = end + 90.0
    while time.monotonic() < deadline:
        pump()
        done = all(any(b == i and st == "OPTIMAL" for _, b, st in seen) for i in valid)
        quiet_since = max([end] + [ts for ts, _, _ in seen])
        if done and time.monotonic() - quiet_since > 1.5:
            break
        time.sleep(0.02)
    else:
        print(f"warning: not every field reached OPTIMAL within 90 s: {seen[-5:]}", file=sys.stderr)
    node.send_signal(signal.SIGTERM)
    code = node.wait(timeout=20)
    # One bag directory per run (rosbag2 layout), one file in it for a run this short.
    files = sorted(run_log_dir.glob("speed_advisor_*/speed_advisor_*.mcap"))
    if code != 0 or len(files) != 1:
        sys.exit(f"node exit {code}, run log files {files}; log {log_path}")
    shutil.copyfile(files[0], out_path)
    print(json.dumps({"bag": str(out_path), "sent": len(events), "advisories": len(seen)}))


if __name__ == "__main__":
    main()

"""Run logs read by rosbags, an independent pure-Python rosbag2 implementation: it opens
every run's bag directory (through its metadata.yaml), every bag in bags/ and every single
MCAP file, and decodes every message from the schemas stored in the files (an empty type
store: nothing is known in advance)."""

import os
import subprocess
from collections import Counter
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))
BAGS = sorted((ROOT / "bags").glob("*.mcap"))


def recorded_qos(path):
    """{topic: [(reliability, durability, history, depth), ...]} as rosbags reads a bag's
    offered_qos_profiles (from metadata.yaml for a directory, channel metadata for a file)."""
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        return {c.topic: [(q.reliability.name, q.durability.name, q.history.name, q.depth)
                          for q in c.ext.offered_qos_profiles] for c in reader.connections}


def decode_all(path):
    """(topic, log time, message) of every message of a bag directory or file."""
    out = []
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for conn, t, raw in reader.messages():
            out.append((conn.topic, t, reader.deserialize(raw, conn.msgtype)))
        total = reader.message_count
    assert total == len(out)
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rosbags")
    out = subprocess.run(
        [BIN, "bag", "write-demo", str(tmp), "--messages", "200", "--simulated-clock", "--max-file-bytes", "20000"],
        capture_output=True, text=True, timeout=60,
    )
    assert out.returncode == 0, out.stderr
    (run,) = [p for p in tmp.iterdir() if p.is_dir()]
    return run


def test_a_run_directory_is_one_rosbag2_bag(run_dir):
    files = sorted(run_dir.glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    assert len(files) >= 3, files
    assert (run_dir / "metadata.yaml").is_file()
    messages = decode_all(run_dir)
    counts = Counter(topic for topic, _, _ in messages)
    # 200 rounds of a bump, an advisory and a trace; a diagnostics array every tenth.
    assert counts == {"/speed_bump": 200, "/speed_advisory": 200, "/speed_advisor/trace": 200, "/diagnostics": 20}
    bumps = [m for topic, _, m in messages if topic == "/speed_bump"]
    assert [b.id for b in bumps] == [i // 10 + 1 for i in range(200)]
    advisories = [m for topic, _, m in messages if topic == "/speed_advisory"]
    assert [a.reason for a in advisories] == [f"demo {i}" for i in range(200)]
    # Log times in order, 100 ms apart per round, from the simulated clock.
    times = [t for topic, t, _ in messages if topic == "/speed_bump"]
    assert times == [1_700_000_000_000_000_000 + i * 100_000_000 for i in range(200)]


def test_every_single_file_of_a_run_opens_and_decodes(run_dir):
    total = Counter()
    for f in sorted(run_dir.glob("*.mcap")):
        for topic, _, _ in decode_all(f):
            total[topic] += 1
    assert total["/speed_bump"] == 200 and total["/diagnostics"] == 20


def test_every_topic_records_the_qos_the_node_uses(run_dir):
    # What `ros2 bag play` offers on replay: the advisories transient local, so that the
    # node's late-joining readers still match; the rest volatile. tests/dds checks that these
    # are what the node announces over DDS.
    volatile = [("RELIABLE", "VOLATILE", "KEEP_LAST", 10)]
    want = {"/speed_bump": volatile, "/speed_advisory": [("RELIABLE", "TRANSIENT_LOCAL", "KEEP_LAST", 10)],
            "/diagnostics": volatile, "/speed_advisor/trace": volatile}
    assert recorded_qos(run_dir) == want
    for f in sorted(run_dir.glob("*.mcap")):
        assert recorded_qos(f) == want, f


def test_reindexed_metadata_is_read_the_same(run_dir, tmp_path):
    before = decode_all(run_dir)
    qos_before = recorded_qos(run_dir)
    (run_dir / "metadata.yaml").unlink()
    out = subprocess.run([BIN, "bag", "reindex", str(run_dir)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "620 messages" in out.stdout, out.stdout
    after = decode_all(run_dir)
    assert [(t, s) for t, s, _ in before] == [(t, s) for t, s, _ in after]
    assert recorded_qos(run_dir) == qos_before


@pytest.mark.parametrize("bag", BAGS, ids=[b.name for b in BAGS])
def test_every_bundled_bag_opens_and_decodes(bag):
    messages = decode_all(bag)
    counts = Counter(topic for topic, _, _ in messages)
    assert counts["/speed_bump"] > 0 and counts["/speed_advisory"] > 0, counts
    # Recorded by the node, with the QoS its endpoints use (scripts/make_bags.sh).
    assert recorded_qos(bag)["/speed_advisory"] == [("RELIABLE", "TRANSIENT_LOCAL", "KEEP_LAST", 10)]

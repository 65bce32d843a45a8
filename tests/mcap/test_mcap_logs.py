"""Run logs read by an independent MCAP reader.

`mcap_ros2` decodes every message from the `ros2msg` schema text stored in the file, so these
tests check our schema texts and our CDR as well as the MCAP framing. The logs come from the
hidden `speed-advisor bag write-demo`, whose messages are a known function of the round
number (src/cli/bag.rs, `demo_round`).
"""

import io
import os
import queue
import signal
import subprocess
import threading
import time
import warnings
from collections import Counter
from pathlib import Path

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    from mcap_ros2.decoder import DecoderFactory
    from mcap_ros2.reader import read_ros2_messages

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))

TOPICS = {
    "/speed_bump": "speed_advisor_msgs/msg/SpeedBump",
    "/speed_advisory": "speed_advisor_msgs/msg/SpeedAdvisory",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/speed_advisor/trace": "speed_advisor_msgs/msg/OptimiserTrace",
}


def run_bin(*args, timeout=60):
    return subprocess.run([BIN, *map(str, args)], capture_output=True, text=True, timeout=timeout, check=True)


def expected_counts(rounds):
    return {
        "/speed_bump": rounds,
        "/speed_advisory": rounds,
        "/speed_advisor/trace": rounds,
        "/diagnostics": (rounds + 9) // 10,
    }


def check_round(topic, i, msg, log_time_ns):
    """The fields of round i's message on topic, as demo_round makes them."""
    assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == log_time_ns
    assert msg.header.frame_id == "base_link"
    k = i % 10
    bump_id = i // 10 + 1
    if topic == "/speed_bump":
        assert (msg.id, msg.shape, msg.count) == (bump_id, (i // 10) % 3, 3)
        assert msg.height == 0.01 + 0.001 * k
        assert (msg.width, msg.spacing, msg.ramp) == (0.5, 0.5, 0.0)
        assert msg.distance == 60.0 - k
        assert (msg.ego_speed, msg.confidence) == (12.5, 0.75)
    elif topic == "/speed_advisory":
        assert (msg.bump_id, msg.status) == (bump_id, i % 4)
        assert msg.speed == 4.0 + 0.01 * i
        assert (msg.damping_front, msg.damping_rear) == (1997.0, 1575.0)
        assert (msg.objective, msg.improvement) == (0.8, 0.2)
        assert (msg.rms_tyre_load_front_n, msg.rms_body_acceleration_mps2) == (400.0, 0.9)
        assert bool(msg.wheel_lift) == (i % 2 == 1)
        assert bool(msg.warm_started) == (i % 3 == 0)
        assert (msg.generations, msg.evaluations) == (i, 30 * i)
        assert msg.distance_to_bump == 60.0 - k
        assert msg.reason == f"demo {i}"
    elif topic == "/speed_advisor/trace":
        assert (msg.bump_id, msg.generation, msg.evaluations) == (bump_id, i + 1, 30 * (i + 1))
        assert (msg.best_affinity, msg.best_speed) == (1.25, 4.74)
    elif topic == "/diagnostics":
        assert len(msg.status) == 1
        status = msg.status[0]
        assert (status.level, status.name, status.message, status.hardware_id) == (0, "speed_advisor", "ok", "")
        assert [(v.key, v.value) for v in status.values] == [("round", str(10 * i))]
    else:
        pytest.fail(f"unexpected topic {topic}")


def check_messages(messages):
    """Checks (topic, log_time_ns, ros_msg) triples in file order, per topic in round order;
    returns the counts per topic."""
    index = Counter()
    for topic, log_time_ns, msg in messages:
        check_round(topic, index[topic], msg, log_time_ns)
        index[topic] += 1
    return dict(index)


def read_decoded(path):
    """All messages via the seeking reader (uses the summary), in file order."""
    out = []
    for m in read_ros2_messages(str(path), log_time_order=False):
        assert m.schema.encoding == "ros2msg"
        assert m.channel.message_encoding == "cdr"
        assert m.schema.name == TOPICS[m.channel.topic]
        out.append((m.channel.topic, m.log_time_ns, m.ros_msg))
    return out


class _Unseekable(io.RawIOBase):
    """A file seen as a stream, so that mcap reads it front to back without the summary, as a
    file cut short by a crash must be read."""

    def __init__(self, f):
        self._f = f

    def readable(self):
        return True

    def seekable(self):
        return False

    def readinto(self, b):
        return self._f.readinto(b)


def read_stream(path):
    """Messages of a possibly truncated file, read as a stream: (messages, error at the end)."""
    out, error = [], None
    with open(path, "rb") as f:
        reader = make_reader(_Unseekable(f), decoder_factories=[DecoderFactory()])
        try:
            for schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
                assert schema.name == TOPICS[channel.topic]
                out.append((channel.topic, message.log_time, msg))
        except McapError as e:  # the cut-off record at the end
            error = e
    return out, error


def mcap_files(directory):
    """The files of the one run in a log directory (its bag directory), in rotation order."""
    return sorted(Path(directory).glob("speed_advisor_*/*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))


def test_every_message_decodes_with_the_independent_reader(tmp_path):
    rounds = 50
    out = run_bin("bag", "write-demo", tmp_path, "--messages", rounds, "--simulated-clock")
    assert "finished" in out.stdout
    (path,) = mcap_files(tmp_path)
    assert check_messages(read_decoded(path)) == expected_counts(rounds)
    # Chunk and data-section CRCs hold (the stream reader checks both).
    with open(path, "rb") as f:
        crc_checked = make_reader(_Unseekable(f), validate_crcs=True)
        assert sum(1 for _ in crc_checked.iter_messages(log_time_order=False)) == 155
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == sum(expected_counts(rounds).values())
        assert {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()} == TOPICS
        for c in summary.channels.values():
            assert "offered_qos_profiles" in c.metadata
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    # rosbag2 (Iron and later) reads the channels' offered_qos_profiles in their integer form
    # (metadata version 8 and before, as written) only in a file whose rosbag2 record has no
    # serialized_metadata; without the record it would read them as version 9's names.
    assert set(metadata["rosbag2"]) == {"ROS_DISTRO"}, metadata["rosbag2"]
    params = metadata["speed_advisor.parameters"]
    assert len(params) > 10 and all(isinstance(v, str) for v in params.values())
    # bag info agrees.
    info = run_bin("bag", "info", path).stdout
    assert "Messages:          155" in info
    for topic, ty in TOPICS.items():
        assert f"Topic: {topic}" in info and f"Type: {ty}" in info


def test_rotated_files_each_decode_and_together_hold_the_run(tmp_path):
    rounds = 200
    run_bin("bag", "write-demo", tmp_path, "--messages", rounds, "--simulated-clock", "--max-file-bytes", 30000)
    files = mcap_files(tmp_path)
    assert len(files) >= 3
    messages = []
    for path in files:
        part = read_decoded(path)
        assert part, f"{path.name} is empty"
        messages += part
    assert check_messages(messages) == expected_counts(rounds)


def test_kill_9_loses_only_the_open_chunk_and_recover_completes_the_file(tmp_path):
    proc = subprocess.Popen(
        [BIN, "bag", "write-demo", str(tmp_path), "--messages", "1000000", "--interval-ms", "2", "--flush-interval", "0.2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    path, flushed = None, 0
    deadline = time.monotonic() + 30
    try:
        # Wait for at least three flushes and some hundreds of messages, bounded in time.
        flushes = 0
        while time.monotonic() < deadline and (flushes < 3 or flushed < 200):
            try:
                line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            if line.startswith("file "):
                path = Path(line[5:].strip())
            elif line.startswith("flushed "):
                flushed = int(line.split()[1])
                flushes += 1
        assert proc.poll() is None, f"writer exited early: {proc.stderr.read()}"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    assert path is not None and flushed >= 200, f"writer reported {flushed} flushed messages"

    # The file has no summary: read as a stream, everything flushed before the kill is there.
    survived, error = read_stream(path)
    assert error is not None, "a killed writer leaves no footer"
    counts = check_messages(survived)
    assert len(survived) >= flushed
    assert counts["/speed_bump"] >= counts["/speed_advisory"] >= counts["/speed_advisor/trace"]

    # bag info reads the damaged file too.
    info = run_bin("bag", "info", path).stdout
    assert "incomplete" in info

    recovered = tmp_path / "recovered.mcap"
    out = run_bin("bag", "recover", path, "-o", recovered).stdout
    assert f"recovered {len(survived)} messages" in out
    again = read_decoded(recovered)
    assert [(t, lt) for t, lt, _ in again] == [(t, lt) for t, lt, _ in survived]
    assert check_messages(again) == counts
    with open(recovered, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(survived)
        assert {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()} == TOPICS
        assert "speed_advisor.parameters" in {m.name for m in reader.iter_metadata()}


def test_a_file_cut_inside_a_chunk_recovers_its_whole_chunks(tmp_path):
    rounds = 60
    # Simulated 100 ms rounds and a 0.25 s flush interval: a chunk every three rounds.
    run_bin("bag", "write-demo", tmp_path, "--messages", rounds, "--simulated-clock", "--flush-interval", 0.25)
    (path,) = mcap_files(tmp_path)
    whole = read_decoded(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    survived, error = read_stream(cut)
    assert error is not None
    assert 0 < len(survived) < len(whole)
    assert [(t, lt) for t, lt, _ in survived] == [(t, lt) for t, lt, _ in whole[: len(survived)]]
    check_messages(survived)
    out = run_bin("bag", "recover", cut).stdout
    recovered = tmp_path / "cut.recovered.mcap"
    assert f"recovered {len(survived)} messages" in out and str(recovered) in out
    again = read_decoded(recovered)
    assert [(t, lt) for t, lt, _ in again] == [(t, lt) for t, lt, _ in survived]

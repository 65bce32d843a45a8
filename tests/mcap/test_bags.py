"""The bundled bags read by the independent Python reader (mcap + mcap-ros2-support): every
message of every bag decodes from the schema text stored in the file, on the expected topics
with the expected types, in the counts the summary states and the scripted stream implies."""

import math
import warnings
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    from mcap_ros2.decoder import DecoderFactory

ROOT = Path(__file__).resolve().parents[2]
BAGS = sorted((ROOT / "bags").glob("*.mcap"))
TOPICS = {
    "/speed_bump": "speed_advisor_msgs/msg/SpeedBump",
    "/speed_advisory": "speed_advisor_msgs/msg/SpeedAdvisory",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/speed_advisor/trace": "speed_advisor_msgs/msg/OptimiserTrace",
}
# scripts/scripted_perception.py: field 1 at 10 Hz for 0-2.9 s and 4.5-5.5 s (41), field 2
# for 4.0-5.5 s (16), one invalid detection.
SPEED_BUMPS = {1: 41, 2: 16, 90: 1}
SHAPES = {"trapezoid": 0, "half_sine": 1, "rectangular": 2}


@pytest.mark.parametrize("bag", BAGS, ids=[b.stem for b in BAGS])
def test_bag_decodes_completely(bag):
    assert bag.stat().st_size < 1024 * 1024
    with open(bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None, "a bag must be a finished file"
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(TOPICS), channels.keys()
        for topic, channel in channels.items():
            schema = summary.schemas[channel.schema_id]
            assert (schema.name, schema.encoding, channel.message_encoding) == (TOPICS[topic], "ros2msg", "cdr")
        counts = Counter()
        bumps = Counter()
        statuses = Counter()
        nan_heights = 0
        for schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            counts[channel.topic] += 1
            if channel.topic == "/speed_bump":
                bumps[msg.id] += 1
                nan_heights += math.isnan(msg.height)
                if msg.id != 90:
                    assert msg.shape == SHAPES[bag.stem.removeprefix("exit_ramp_")]
            elif channel.topic == "/speed_advisory":
                statuses[(msg.bump_id, msg.status)] += 1
            elif channel.topic == "/diagnostics":
                assert msg.status[0].name == "speed_advisor: optimiser"
        stats = summary.statistics.channel_message_counts
        assert {t: stats.get(c.id, 0) for t, c in channels.items()} == {t: counts.get(t, 0) for t in TOPICS}
        assert dict(bumps) == SPEED_BUMPS
        assert nan_heights == 1
        assert statuses[(90, 3)] == 1, statuses  # REJECTED
        assert statuses[(1, 0)] >= 1 and statuses[(2, 0)] >= 1, statuses  # OPTIMAL
        assert counts["/diagnostics"] >= 1 and counts["/speed_advisor/trace"] >= 1
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        params = metadata["speed_advisor.parameters"]
        assert params["optimiser.generations"] == "8" and params["node.road_speed_limit_mps"] == "16.67"

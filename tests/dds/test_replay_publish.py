"""`speed-advisor replay BAG --publish` drives a live node over real DDS, inside a private
network namespace (loopback only): the node's advisories, read with Cyclone DDS, cover every
field of the bag, and the invalid detection is REJECTED as in the recording. With `--clock`,
the player publishes the recorded time on /clock as `ros2 bag play --clock` does, and a node
run with `use_sim_time:=true` stamps its advice with it."""

import os
import re
import sys
from pathlib import Path

from mcap.reader import make_reader

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))
BAG = ROOT / "bags" / "exit_ramp_half_sine.mcap"
RATE = 2.0  # scenario_publish.py's --rate
LINGER_S = 1.0  # the player's stay on the graph after its last message (wall s)


def play(tmp_path, *mode):
    log = tmp_path / "node.log"
    argv = [str(Path(__file__).with_name("scenario_publish.py")), BINARY, str(BAG), str(log), *mode]
    result = run_scenario(argv, log, timeout_s=120)
    player = result["player"]
    assert player["code"] == 0, player
    assert "published 58 SpeedBump messages on /speed_bump" in player["stdout"], player
    got = result["advisories"]
    for bump_id in (1, 2):
        assert any(a["bump_id"] == bump_id and a["status"] == "OPTIMAL" for a in got), (bump_id, got[-5:], result["node_log"][-2000:])
    rejected = [a for a in got if a["bump_id"] == 90]
    assert [a["status"] for a in rejected] == ["REJECTED"] and "height" in rejected[0]["reason"], rejected
    assert result["node_exit"] == 0
    # A clean run and stop log no ERROR, and no WARN for routine fragmented datagrams.
    for who, text in (("node", result["node_log"]), ("player", player["stderr"])):
        assert "[ERROR]" not in text and "Message size" not in text, (who, text[-2000:])
    return result


def bump_log_times_ns():
    """The bag's SpeedBump log times, read with the independent mcap reader."""
    with open(BAG, "rb") as f:
        return [m.log_time for schema, _, m in make_reader(f).iter_messages()
                if schema.name == "speed_advisor_msgs/msg/SpeedBump"]


def test_published_bag_drives_a_live_node(tmp_path):
    result = play(tmp_path)
    assert result["clock_ns"] == [], "no /clock without --clock"
    assert "clock" not in result["player"]["stdout"]


def test_published_clock_drives_a_sim_time_node(tmp_path):
    result = play(tmp_path, "clock")
    times = bump_log_times_ns()
    clock = result["clock_ns"]
    assert len(clock) > 20, clock
    # The recorded time: held at the first message's until playing, never back, and past the
    # last message's by about the linger at the playback rate.
    assert clock[0] == times[0], (clock[:3], times[0])
    assert all(b >= a for a, b in zip(clock, clock[1:])), "the clock went back"
    assert times[-1] <= clock[-1] <= times[-1] + (LINGER_S * RATE + 1.0) * 1e9, (clock[-1], times[-1])
    m = re.search(r"published (\d+) clock messages on /clock, ([\d.]+) s to ([\d.]+) s", result["player"]["stdout"])
    assert m, result["player"]["stdout"]
    assert int(m[1]) >= len(clock)
    assert abs(float(m[2]) - times[0] * 1e-9) < 1e-3 and abs(float(m[3]) - clock[-1] * 1e-9) < 1e-3, m[0]
    assert "warning" not in result["player"]["stderr"], result["player"]["stderr"]
    # Every advice is stamped with the played clock, not the wall clock (hours later).
    stamps = [a["stamp_ns"] for a in result["advisories"]]
    assert stamps and all(times[0] <= s <= clock[-1] for s in stamps), (stamps, times[0], clock[-1])

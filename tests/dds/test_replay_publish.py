"""`speed-advisor replay BAG --publish` drives a live node over real DDS, inside a private
network namespace (loopback only): the node's advisories, read with Cyclone DDS, cover every
field of the bag, and the invalid detection is REJECTED as in the recording."""

import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))
BAG = ROOT / "bags" / "exit_ramp_half_sine.mcap"


def test_published_bag_drives_a_live_node(tmp_path):
    log = tmp_path / "node.log"
    result = run_scenario([str(Path(__file__).with_name("scenario_publish.py")), BINARY, str(BAG), str(log)], log, timeout_s=120)
    player = result["player"]
    assert player["code"] == 0, player
    assert "published 58 SpeedBump messages on /speed_bump" in player["stdout"], player
    got = result["advisories"]
    for bump_id in (1, 2):
        assert any(a["bump_id"] == bump_id and a["status"] == "OPTIMAL" for a in got), (bump_id, got[-5:], result["node_log"][-2000:])
    rejected = [a for a in got if a["bump_id"] == 90]
    assert [a["status"] for a in rejected] == ["REJECTED"] and "height" in rejected[0]["reason"], rejected
    assert result["node_exit"] == 0

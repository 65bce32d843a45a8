"""Issue 13 §4: the optional Autoware velocity-limit output over real DDS against Cyclone,
in a private network namespace, with Autoware's DDS type and topic names."""

import os
import struct
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))
EGO_MPS = 5.0
MARGIN_M = 15.0
DECELERATION_MPS2 = 2.0  # node.comfortable_deceleration_mps2's default
FALLBACK_MPS = 10.0 / 3.6  # node.fallback_speed_mps's default


def scenario(tmp_path_factory, mode):
    assert Path(BINARY).exists(), f"build the node first: {BINARY} is missing"
    tmp = tmp_path_factory.mktemp(f"velocity_limit_{mode}")
    log = tmp / "node.log"
    script = str(Path(__file__).with_name("scenario_velocity_limit.py"))
    return run_scenario([script, BINARY, str(log), mode], log, timeout_s=90)


@pytest.fixture(scope="module")
def on(tmp_path_factory):
    return scenario(tmp_path_factory, "on")


@pytest.fixture(scope="module")
def off(tmp_path_factory):
    return scenario(tmp_path_factory, "off")


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def test_limit_is_the_advised_speed_sent_within_braking_distance(on):
    assert on["limits"], on["node_log"][-2000:]
    first = on["limits"][0]
    advised = [a for a in on["advisories"][:first["advice_count"]] if a["bump_id"] == 1 and a["status"] != "REJECTED"]
    assert advised, on["advisories"]
    v = advised[-1]["speed"]
    assert first["max_velocity"] == f32(v), (first, advised[-1])
    assert first["sender"] == "speed_advisor"
    assert first["use_constraints"] is True
    assert first["min_acceleration"] == f32(-1.5)
    # Not before the car is within the braking distance plus the margin (one detection step
    # and the 10 ms tick of slack), and not long after.
    needed = max(0.0, (EGO_MPS ** 2 - v ** 2) / (2 * DECELERATION_MPS2)) + MARGIN_M
    assert first["distance"] is not None
    assert first["distance"] <= needed + 0.5 + 1e-9, (first, needed)
    assert first["distance"] >= needed - 1.0, (first, needed)


def before_the_block(samples, run):
    return [s for s in samples if s["t"] < run["events"]["block"]]


def test_limit_is_cleared_once_the_field_is_passed(on):
    clears = before_the_block(on["clears"], on)
    assert clears, on["node_log"][-2000:]
    clear = clears[-1]
    assert clear["command"] is True and clear["sender"] == "speed_advisor"
    # After the last detection (2 m out): the field is left by dead reckoning, not before.
    assert clear["distance"] is None, clear
    assert clear["t"] > before_the_block(on["limits"], on)[-1]["t"]
    assert on["node_exit"] == 0, on["node_log"][-2000:]


def test_an_infeasible_advice_is_limited_to_the_fallback_speed(on):
    block = [a for a in on["advisories"] if a["bump_id"] == 2 and a["status"] == "OPTIMAL"]
    assert block, on["node_log"][-2000:]
    # No point meets the limits; the least-violating one is well above a crawl.
    assert block[-1]["metrics_computed"] and not block[-1]["feasible"], block[-1]
    assert block[-1]["speed"] > 2 * FALLBACK_MPS, block[-1]
    limits = [m for m in on["limits"] if m["t"] >= on["events"]["block"]]
    assert limits, on["node_log"][-2000:]
    # node.fallback_speed_mps's default, 10 km/h, not the advised speed.
    assert limits[-1]["max_velocity"] == f32(FALLBACK_MPS), (limits, block[-1])
    assert limits[-1]["distance"] == 5.0, limits


def test_nothing_is_published_with_the_topic_empty(off):
    assert any(a["status"] == "OPTIMAL" for a in off["advisories"])
    assert off["limit_writers"] == 0
    assert off["limits"] == [] and off["clears"] == []
    assert off["node_exit"] == 0, off["node_log"][-2000:]

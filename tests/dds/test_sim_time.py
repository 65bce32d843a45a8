"""`use_sim_time` over real DDS against Cyclone, in a private network namespace: the node
takes the simulated clock of `/clock` (`rosgraph_msgs/msg/Clock`, as `ros2 bag play --clock`
publishes it), stamps every message with it, and dead-reckons the car on it: a held clock
holds the car, a clock moved on moves it past the field; `use_sim_time` set to false at run
time brings back the system clock, while /clock goes on. /diagnostics is timed on the same
clock."""

import os
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))
T0_S = 1000.0


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    assert Path(BINARY).exists(), f"build the node first: {BINARY} is missing"
    tmp = tmp_path_factory.mktemp("sim_time")
    log = tmp / "node.log"
    script = str(Path(__file__).with_name("scenario_sim_time.py"))
    result = run_scenario([script, BINARY, str(log)], log, timeout_s=90)
    result["run_logs"] = sorted((tmp / "runlog").glob("speed_advisor_*/*.mcap"))
    return result


def test_the_run_log_records_use_sim_time_and_its_switch(run):
    assert len(run["run_logs"]) == 1, run["run_logs"]
    with open(run["run_logs"][0], "rb") as f:
        recorded = [m.metadata["use_sim_time"] for m in make_reader(f).iter_metadata()
                    if m.name == "speed_advisor.parameters"]
    # Started with it on, then a further record when it was switched off (readers take the
    # last).
    assert recorded[0] == "true" and recorded[-1] == "false", recorded


def test_advice_is_stamped_with_the_simulated_clock(run):
    advised = [a for a in run["advisories"] if a["bump_id"] == 1]
    assert any(a["status"] == "OPTIMAL" for a in advised), run["node_log"][-2000:]
    # Taken while the clock held at T0: every stamp is T0 exactly, not the system clock.
    held = [a for a in advised if a["sim"] == T0_S]
    assert held and all(a["stamp"] == T0_S for a in held), held


def test_the_distance_makes_up_the_detections_latency_on_the_simulated_clock(run):
    # Detected 200 m ahead at 5 m/s, stamped 0.4 s before the held clock's T0: 2 m driven
    # since, and none while the clock holds. From the arrival it would read 200 m.
    held = [a for a in run["advisories"] if a["bump_id"] == 1 and a["sim"] == T0_S and a["distance"] == 200.0]
    assert held, run["advisories"][:5]
    assert all(abs(a["distance_to_bump"] - 198.0) < 1e-9 for a in held), held


def test_the_limit_is_stamped_with_the_simulated_clock(run):
    assert run["limits"], run["node_log"][-2000:]
    first = run["limits"][0]
    assert first["distance"] == 10.0 and first["stamp"] == T0_S, first


def test_a_held_clock_holds_the_car_and_a_moving_one_moves_it_past(run):
    # On the wall clock the car would have passed the field 3 s after the last detection;
    # the simulated clock held for 5 s, then moved 1 s on (5 m: the field still ahead).
    early = [c for c in run["clears"] if c["sim"] < T0_S + 10.0]
    assert early == [], (early, run["events"])
    # Ten simulated seconds on: 50 m driven, the field left behind; cleared, stamped then.
    assert run["clears"], run["node_log"][-2000:]
    assert run["clears"][0]["stamp"] == T0_S + 10.0, run["clears"]
    assert run["node_exit"] == 0, run["node_log"][-2000:]


def test_diagnostics_are_timed_on_the_simulated_clock(run):
    # The clock held at T0 for the first field's search and 5 s more, then moved 1 s and 9 s
    # on: one report for each move (node.diagnostics_period_s 1 s; no catch-up burst), none
    # while it held. On the wall clock there would be one a second, all stamped T0.
    simulated = [d for d in run["diagnostics"] if d["wall"] < run["events"]["switched"]]
    assert [d["stamp"] for d in simulated] == [T0_S + 1.0, T0_S + 10.0], simulated
    # Back on the system clock after the switch: about one a second again.
    after = [d for d in run["diagnostics"] if d["wall"] > run["events"]["switched"] + 1.5]
    assert after and all(abs(d["stamp"] - d["wall"]) < 1.5 for d in after), after


def test_use_sim_time_switched_off_at_run_time_stamps_with_the_system_clock(run):
    assert run["switch"] == [{"successful": True, "reason": ""}], run["switch"]
    second = [a for a in run["advisories"] if a["bump_id"] == 2]
    assert any(a["status"] == "OPTIMAL" for a in second), run["node_log"][-2000:]
    # /clock still said T0 + 10 s; every stamp is the system clock's at the time it came.
    switched = run["events"]["switched"]
    for a in second:
        assert switched - 1.0 <= a["stamp"] <= a["wall"] + 1.0, (a, switched)

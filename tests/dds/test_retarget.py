"""Issue 11's A -> B -> A over real DDS against Cyclone, in a private network namespace: an
estimate that changes back while the optimiser's last generation on the other one runs must
end in OPTIMAL advice for the latest estimate, whose objective is exactly `evaluate`'s at the
advised point."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))
GENERATIONS = 6
SHAPES = {0: "trapezoid", 1: "half-sine", 2: "rectangular"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    assert Path(BINARY).exists(), f"build the node first: {BINARY} is missing"
    tmp = tmp_path_factory.mktemp("retarget")
    log = tmp / "node.log"
    script = str(Path(__file__).with_name("scenario_retarget.py"))
    return run_scenario([script, BINARY, str(log), str(GENERATIONS)], log, timeout_s=150)


def evaluate(road, advice):
    argv = [BINARY, "evaluate", "--json", "--shape", SHAPES[road["shape"]],
            "--height", repr(road["height"]), "--width", repr(road["width"]),
            "--spacing", repr(road["spacing"]), "--ramp", repr(road["ramp"]),
            "--count", str(road["count"]),
            "--speed", repr(advice["speed"]), "--damping-front", repr(advice["damping_front"]),
            "--damping-rear", repr(advice["damping_rear"]),
            # J's v_hi in the node is min(bounds.speed_max_mps, node.road_speed_limit_mps):
            # the scenario keeps the default road limit, 50 km/h.
            "--speed-max", repr(50.0 / 3.6)]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=True)
    return json.loads(out.stdout)["objective"]


def test_the_change_back_was_timed_on_the_last_generation(run):
    t_a = run["events"]["a_again_sent"]
    t_b = run["events"]["b_sent"]
    on_b = [t for t in run["traces"] if t_b < t["t"] <= t_a]
    assert any(t["generation"] == GENERATIONS - 1 for t in on_b), on_b


def test_last_advice_is_optimal_for_a_with_evaluates_objective(run):
    last = run["advisories"][-1]
    assert last["status"] == "OPTIMAL", last
    f_a = evaluate(run["road_a"], last)
    f_b = evaluate(run["road_b"], last)
    assert last["objective"] == f_a, f"advised F {last['objective']}, evaluate on A {f_a}, on B {f_b}"
    assert f_a != f_b


def test_node_stopped_cleanly(run):
    assert run["node_exit"] == 0, run["node_log"][-2000:]


def test_log_level_is_honoured(run):
    # Started with --log-level warn: the node's INFO lines (e.g. "ready on domain") are not
    # printed; its shutdown is still clean.
    assert "ready on domain" not in run["node_log"], run["node_log"][-2000:]
    assert "[INFO]" not in run["node_log"], run["node_log"][-2000:]

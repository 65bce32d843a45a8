"""The node over real DDS against Eclipse Cyclone DDS, inside a private network namespace
(loopback only): advice for a detected field, REJECTED for invalid input, transient-local
late joiners, diagnostics, clean SIGTERM."""

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))
SPEED_MIN_MPS = 5.0 / 3.6  # bounds.speed_min_mps default (5 km/h floor)
SPEED_LIMIT_MPS = 8.0  # the scenario's node.road_speed_limit_mps
DAMPING = (100.0, 2000.0)  # default damping bounds (N s/m)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    assert Path(BINARY).exists(), f"build the node first: {BINARY} is missing"
    tmp = tmp_path_factory.mktemp("dds")
    log = tmp / "node.log"
    run_logs = tmp / "runlog"
    result = run_scenario([str(Path(__file__).with_name("scenario_interop.py")), BINARY, str(log), str(run_logs)], log, timeout_s=120)
    result["run_logs"] = run_logs
    return result


def advice(result, bump_id):
    return [a for a in result["advisories"] if a["bump_id"] == bump_id]


def test_valid_field_gets_bounded_advice(run):
    got = advice(run, 1)
    assert got, f"no advisory for bump 1; node log:\n{run['node_log'][-2000:]}"
    assert got[0]["status"] in ("PROVISIONAL", "FALLBACK", "OPTIMAL"), got[0]
    for a in got:
        assert a["status"] != "REJECTED", a
        assert SPEED_MIN_MPS - 1e-9 <= a["speed"] <= SPEED_LIMIT_MPS + 1e-9, a
        assert DAMPING[0] <= a["damping_front"] <= DAMPING[1] and DAMPING[0] <= a["damping_rear"] <= DAMPING[1], a
        assert a["required_deceleration"] >= 0.0, a
    # Refinement reaches its end (optimiser.generations:=4 in the scenario): OPTIMAL.
    last = got[-1]
    assert last["status"] == "OPTIMAL" and last["reason"] == "", last
    assert last["generations"] == 4 and last["evaluations"] > got[0]["evaluations"], (got[0], last)


@pytest.mark.parametrize("bump_id,field", [(101, "height"), (102, "width"), (103, "shape"), (104, "count")])
def test_invalid_inputs_are_rejected_with_reason(run, bump_id, field):
    got = advice(run, bump_id)
    assert got, f"no advisory for invalid bump {bump_id}"
    assert got[0]["status"] == "REJECTED", got[0]
    assert field in got[0]["reason"], got[0]
    assert got[0]["speed"] == 0.0


def test_node_keeps_serving_and_warm_starts(run):
    got = advice(run, 2)
    assert got, "no advisory for bump 2 sent after the invalid ones"
    assert got[0]["status"] != "REJECTED", got[0]
    assert got[0]["warm_started"], f"bump 2 is like bump 1 and should start from its solution: {got[0]}"


def test_the_distance_makes_up_the_stamped_latency(run):
    # Bump 2, 40 m out at 12 m/s, was measured 0.8 s before it was sent: every advice for it
    # has the car at least 9.6 m nearer, and no nearer than the time since the measurement
    # (to its receipt here) allows. From the arrival, the first advice (within the 0.5 s
    # budget) would read more than 34 m.
    got = advice(run, 2)
    assert got, "no advisory for bump 2"
    speed_mps, latency_s = 12.0, run["latency_s"]
    for a in got:
        assert a["distance_to_bump"] <= 40.0 - speed_mps * latency_s + 1e-6, a
        since_s = latency_s + a["t"] - run["sent_2"]
        assert a["distance_to_bump"] >= 40.0 - speed_mps * since_s - 1e-6, (a, since_s)
    # Bump 1 had no stamp: counted from its arrival, and said so on /diagnostics.
    last = [d for d in run["diagnostics"] if d["name"] == "speed_advisor: optimiser"][-1]
    assert last["values"]["stamps_unused"] == "1", last
    assert last["values"]["last_stamp_unused"] == "bump 1: header.stamp is not set", last


def test_late_joiner_gets_last_advice(run):
    assert run["late"], "a late transient-local reader received nothing"
    last = run["advisories"][-1]
    assert any(a["bump_id"] == last["bump_id"] and a["status"] == last["status"] and a["speed"] == last["speed"] for a in run["late"]), (last, run["late"][-3:])


def test_diagnostics_published(run):
    names = {d["name"] for d in run["diagnostics"]}
    assert "speed_advisor: optimiser" in names, names
    last = [d for d in run["diagnostics"] if d["name"] == "speed_advisor: optimiser"][-1]
    assert int(last["values"]["rejected_inputs"]) >= 4, last
    # The kernel the node runs with simulation.kernel: auto, the widest this processor has.
    flags = set()
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
                break
    widest = ("avx512" if {"avx512f", "avx512vl", "avx512dq"} <= flags
              else "avx2" if "avx2" in flags else "baseline")
    assert last["values"]["batch_kernel"] == widest, (last, widest)


def test_clean_shutdown_on_sigterm(run):
    assert run["node_exit"] == 0, run["node_exit"]


def test_run_log_finished_on_sigterm(run):
    files = sorted(run["run_logs"].glob("speed_advisor_*/speed_advisor_*.mcap"))
    assert len(files) == 1, files
    info = subprocess.run([BINARY, "bag", "info", str(files[0])], capture_output=True, text=True, timeout=30)
    assert info.returncode == 0, info.stderr
    # A finished file has its summary: bag info reads the counts from it.
    for topic in ("/speed_bump", "/speed_advisory", "/diagnostics"):
        assert topic in info.stdout, info.stdout
    assert "run log finished" in run["node_log"], run["node_log"][-2000:]
    # One OptimiserTrace per generation: bumps 1 and 2 each ran generations 0..4.
    import re
    count = re.search(r"/speed_advisor/trace\s*\|.*?Count: (\d+)", info.stdout)
    assert count and int(count.group(1)) >= 10, info.stdout


def test_run_log_records_the_qos_the_node_uses(run):
    # rosbags (an independent rosbag2 reader) reads the recorded QoS from the run's
    # metadata.yaml; `ros2 bag play` offers it. It must be what the node's writers announce in
    # discovery (for its SpeedBump input, what its reader requests), or a replay would not
    # match the node's readers and subscribers (a transient-local /speed_advisory reader
    # matches no volatile writer).
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    (run_dir,) = run["run_logs"].glob("speed_advisor_*/")
    with AnyReader([run_dir], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        recorded = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    endpoint = {"/speed_bump": "reader", "/speed_advisory": "writer", "/diagnostics": "writer",
                "/speed_advisor/trace": "writer"}
    assert set(recorded) == set(endpoint), recorded
    for topic, kind in endpoint.items():
        (qos,) = recorded[topic]
        announced = run["endpoints"].get(f"{kind} rt{topic}")
        assert announced, f"the node's {kind} of {topic} was not seen: {run['endpoints']}"
        assert qos.reliability.name.lower() == announced["reliability"].lower(), (topic, qos, announced)
        assert qos.durability.name.replace("_", "").lower() == announced["durability"].lower(), (topic, qos, announced)
        assert qos.history.name == "KEEP_LAST" and qos.depth == 10, (topic, qos)


def test_comfort_mode_advice_carries_the_comfort_fields(run):
    """The default objective is comfort: every optimised advisory carries its comfort and safety
    figures, and its objective is J with v_hi the road limit (8 m/s) and v_lo the speed floor."""
    optimised = [a for a in run["advisories"] if a["bump_id"] in (1, 2) and a["status"] in ("PROVISIONAL", "OPTIMAL")]
    assert optimised, "no optimised advisory"
    v_lo, v_hi, mtvv_limit = SPEED_MIN_MPS, SPEED_LIMIT_MPS, 3.0
    for a in optimised:
        assert a["objective_mode"] == 0, a  # OBJECTIVE_COMFORT
        assert a["metrics_computed"], a
        assert math.isfinite(a["worst_mtvv_mps2"]) and a["worst_mtvv_mps2"] > 0.0, a
        assert a["worst_vdv_mps1_75"] > 0.0, a
        assert 0.0 <= a["min_tyre_load_ratio"] <= 3.0 and 0.0 < a["max_deflection_m"] < 0.5, a
        assert a["paper_objective"] > 0.0, a
        assert 1 <= a["limited_by"] <= 5, a  # SPEED_LIMIT .. INFEASIBLE
        if a["feasible"]:
            j = v_hi / a["speed"] + 0.01 * a["worst_mtvv_mps2"] / mtvv_limit
            assert abs(a["objective"] - j) <= 1e-9 * j, (a, j)
        else:
            assert a["limited_by"] == 5 and a["objective"] > v_hi / v_lo + 1.0, a
    for a in run["advisories"]:
        if a["status"] in ("FALLBACK", "REJECTED"):
            assert not a["metrics_computed"] and a["limited_by"] == 0 and a["worst_mtvv_mps2"] == 0.0, a

"""`ros2 param get/set` in both forms of ROS 2's DDS RMWs, on the same services, inside a
private network namespace (loopback only; vendor/ros2-client/PATCH.md):
- rmw_cyclonedds: a Cyclone DDS client puts rmw_cyclonedds's 16-byte header (client id,
  sequence number) before each request on the raw rq/ topics and expects it echoed before
  the reply on rr/ (scenario_params_cyclone.py); it also reads /parameter_events and the
  advice for a field sent after the valid set;
- rmw_fastrtps: a Fast DDS C++ peer, built here, sends no payload header and the
  related-sample-identity inline QoS, and matches each reply by its related-sample-identity
  (fastdds_params_peer.cpp, scenario_params_fastdds.py); it also sends a field on
  /speed_bump and reads its advice on /speed_advisory (UDP only).
Each gets a parameter, sets it to a valid value, to a negative one and to a string (both
refused with the reason), gets it again, and describes it and others. A second rmw_cyclonedds client creates its
response reader only after its request is out, and still gets the response; a third writes 32
requests back to back and gets every reply."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import run_scenario, PARAMETER_DOUBLE  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))
NAME = "node.road_speed_limit_mps"
START_LIMIT_MPS = 8.0  # both scenarios' -p value
NEW_LIMIT_MPS = 5.0  # both scenarios' valid set
FORMS = ["rmw_cyclonedds", "rmw_fastrtps"]


def scenario(argv, log):
    result = run_scenario(argv, log, timeout_s=120)
    assert result["node_exit"] == 0, result["node_exit"]
    result["by_kind"] = {c["kind"]: c for c in result["calls"]}
    return result


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each form's scenario, run once (lazily) for all tests of this module."""
    assert Path(BINARY).exists(), f"build the node first: {BINARY} is missing"
    tmp = tmp_path_factory.mktemp("params")
    done = {}

    def run(form):
        if form in done:
            return done[form]
        log = tmp / f"node-{form}.log"
        if form == "rmw_cyclonedds":
            done[form] = scenario([str(HERE / "scenario_params_cyclone.py"), BINARY, str(log)], log)
        else:
            peer = tmp / "fastdds_params_peer"
            build = subprocess.run(
                ["g++", "-std=c++17", "-O1", "-Wall", "-Wextra", "-Werror", "-o", str(peer),
                 str(HERE / "fastdds_params_peer.cpp"), "-lfastrtps", "-lfastcdr"],
                capture_output=True, text=True, timeout=240)
            assert build.returncode == 0, f"the Fast DDS peer does not build:\n{build.stderr[-4000:]}"
            done[form] = scenario([str(HERE / "scenario_params_fastdds.py"), BINARY, str(log), str(peer),
                                   NAME, str(START_LIMIT_MPS), str(NEW_LIMIT_MPS)], log)
        return done[form]

    return run


def reply(run, kind):
    call = run["by_kind"][kind]
    # No reply in the client's form: the server read the request in another form (and
    # answered nothing) or answered in another form or to another request.
    assert call["reply"] is not None, f"{kind}: no reply matching the request; other replies {call['other_replies']}; node log:\n{run['node_log'][-2000:]}"
    assert not call["other_replies"], call
    return call["reply"]


def test_a_burst_of_requests_is_answered_in_full(runs):
    # 32 gets written back to back by one rmw_cyclonedds client whose writer and reader keep
    # them all: a node whose request reader or reply writer kept fewer than were in flight
    # would lose the older ones (a client keeping only 10, as in the other calls, loses them
    # on its own side: seen with 64).
    burst = runs("rmw_cyclonedds")["burst"]
    assert sorted(burst["answered"]) == burst["seqs"], burst
    assert not burst["other_replies"], burst


@pytest.mark.parametrize("form", FORMS)
def test_get_answers_in_the_clients_form(runs, form):
    values = reply(runs(form), "get_before")
    assert len(values) == 1, values
    assert values[0]["type"] == PARAMETER_DOUBLE and values[0]["double"] == START_LIMIT_MPS, values


@pytest.mark.parametrize("form", FORMS)
def test_valid_set_is_accepted_and_in_force(runs, form):
    run = runs(form)
    assert reply(run, "set_valid") == [{"successful": True, "reason": ""}]
    values = reply(run, "get_after")
    assert values[0]["type"] == PARAMETER_DOUBLE and values[0]["double"] == NEW_LIMIT_MPS, values


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("kind", ["set_negative", "set_string"])
def test_invalid_set_is_refused_with_reason(runs, form, kind):
    results = reply(runs(form), kind)
    assert len(results) == 1 and not results[0]["successful"], results
    assert NAME in results[0]["reason"], results


def test_response_waits_for_the_clients_response_reader(runs):
    # A volatile writer never sends a reader what it wrote before it matched that reader. A
    # client sees its own endpoints match, not the server's, so a server that answers at
    # once can answer into the void (the CI failure of 2026-12-14); the node holds the
    # response until the client's response reader is matched (vendor/ros2-client/PATCH.md).
    run = runs("rmw_cyclonedds")
    values = reply(run, "get_late_reader")
    assert values == [{"type": PARAMETER_DOUBLE, "double": NEW_LIMIT_MPS, "string": ""}], values
    # Released by the match, not sent blind when the wait ran out.
    assert "did not match" not in run["node_log"], run["node_log"][-2000:]


def parameter_table():
    """docs/parameters.md's rows (`speed-advisor params --markdown`) by name: type, range,
    description."""
    rows = {}
    for line in (ROOT / "docs" / "parameters.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[0].startswith("`"):
            rows[cells[0].strip("`")] = {"type": cells[1], "range": cells[3], "description": cells[4]}
    return rows


@pytest.mark.parametrize("form", FORMS)
def test_describe_gives_each_parameters_description_range_and_read_only(runs, form):
    # `ros2 param describe`, in both forms: what the parameters page says of each.
    described = {d["name"]: d for d in reply(runs(form), "describe")}
    table = parameter_table()
    types = {"double": 3, "integer": 2, "string": 4}
    for name in (NAME, "node.first_advice_budget_s", "node.warm_start_cache_size", "node.input_topic"):
        d, row = described[name], table[name]
        assert d["description"] == row["description"], d
        assert d["type"] == types[row["type"]], d
        assert not d["dynamic_typing"], d
    # An open rule in words only; closed ones as the ROS range too (any value between).
    limit = described[NAME]
    assert (limit["additional_constraints"], limit["read_only"]) == (table[NAME]["range"], False), limit
    assert limit["floating_point_range"] == [] and limit["integer_range"] == [], limit
    assert described["node.first_advice_budget_s"]["floating_point_range"] == [[0.001, 60.0, 0.0]]
    assert described["node.warm_start_cache_size"]["integer_range"] == [[0, 100000, 0]]
    # A start-up parameter is read-only (a set is refused).
    topic = described["node.input_topic"]
    assert topic["read_only"] and "start-up" in topic["additional_constraints"], topic
    assert described["no.such_parameter"]["type"] == 0


def test_valid_set_is_announced_on_parameter_events(runs):
    run = runs("rmw_cyclonedds")
    changes = [p for e in run["events"] if e["node"] == "/speed_advisor" for p in e["changed"] + e["new"]]
    assert {"name": NAME, "type": PARAMETER_DOUBLE, "double": NEW_LIMIT_MPS, "string": ""} in changes, run["events"]
    # Refused sets announce nothing.
    assert all(p["name"] != NAME or p["double"] == NEW_LIMIT_MPS for p in changes), changes


@pytest.mark.parametrize("form", FORMS)
def test_next_advice_respects_the_new_limit(runs, form):
    # The SpeedBump goes in and the advice comes out over the same vendor's DDS. At the start
    # limit (8 m/s) this field's advice is close to 8 m/s.
    run = runs(form)
    got = [a for a in run["advisories"] if a["bump_id"] == 1]
    assert got, f"no advisory after the set; node log:\n{run['node_log'][-2000:]}"
    for a in got:
        assert a["status"] != "REJECTED", a
        assert a["speed"] <= NEW_LIMIT_MPS + 1e-9, a

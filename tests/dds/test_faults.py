"""Faults and load over real DDS against Cyclone, in a private network namespace: malformed
samples on the wire, an unwritable log directory, and a soak across 100 bump ids.

The soak runs 5 s at 200 detections/s here; SPEED_ADVISOR_SOAK=long runs the issue's 1000/s for
30 s (or SPEED_ADVISOR_SOAK=RATE:SECONDS)."""

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))
SCENARIO = str(Path(__file__).with_name("scenario_faults.py"))
RUN_LOG = "speed_advisor: run log"
OPTIMISER = "speed_advisor: optimiser"


def soak_load():
    spec = os.environ.get("SPEED_ADVISOR_SOAK", "")
    if spec == "long":
        return 1000.0, 30.0
    if ":" in spec:
        rate, seconds = spec.split(":")
        return float(rate), float(seconds)
    return 200.0, 5.0


def scenario(tmp, *args, timeout_s):
    assert Path(BINARY).exists(), f"build the node first: {BINARY} is missing"
    log = tmp / "node.log"
    return run_scenario([SCENARIO, BINARY, str(log), *args], log, timeout_s=timeout_s)


@pytest.fixture(scope="module")
def malformed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("malformed")
    blocker = tmp / "blocker"
    blocker.write_text("a file where the log directory's parent should be")
    return scenario(tmp, "malformed", str(blocker / "runlogs"), timeout_s=90)


@pytest.fixture(scope="module")
def soak(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("soak")
    rate, seconds = soak_load()
    result = scenario(tmp, "soak", str(tmp / "runlogs"), str(rate), str(seconds), timeout_s=seconds + 90)
    result["run_logs"] = sorted((tmp / "runlogs").glob("speed_advisor_*/speed_advisor_*.mcap"))
    return result


def test_malformed_samples_are_logged_and_dropped(malformed):
    assert malformed["alive_after_malformed"], malformed["node_log"][-2000:]
    assert "cannot read a SpeedBump" in malformed["node_log"], malformed["node_log"][-2000:]
    # Nothing of the garbage became a detection, let alone advice.
    assert not [a for a in malformed["advisories"] if a["bump_id"] == 77], malformed["advisories"]


def test_node_keeps_serving_after_malformed_samples(malformed):
    got = [a for a in malformed["advisories"] if a["bump_id"] == 1]
    assert got and got[0]["status"] != "REJECTED", (got, malformed["node_log"][-2000:])
    assert malformed["node_exit"] == 0, malformed["node_exit"]


def test_unwritable_log_directory_reports_error_and_advice_continues(malformed):
    runlog = [d for d in malformed["diagnostics"] if d["name"] == RUN_LOG]
    assert runlog, {d["name"] for d in malformed["diagnostics"]}
    last = runlog[-1]
    assert last["level"] == 2, last  # ERROR
    assert "blocker" in last["message"], last
    assert int(last["values"]["lost_messages"]) > 0, last
    assert "run log:" in malformed["node_log"] and "advice goes on" in malformed["node_log"]
    # Advice went on meanwhile (bump 1 above).
    assert any(a["bump_id"] == 1 for a in malformed["advisories"])


def test_soak_node_keeps_answering_new_bumps(soak):
    assert soak["alive"], soak["node_log"][-2000:]
    new = [a for a in soak["advisories"] if a["bump_id"] == 9999]
    assert new, f"no advice for a new bump after the load; node log:\n{soak['node_log'][-2000:]}"
    assert new[0]["t"] - soak["sent_new"] < 1.0, new[0]["t"] - soak["sent_new"]
    assert soak["node_exit"] == 0, soak["node_exit"]


def test_soak_memory_is_bounded(soak):
    rss = [r for r in soak["rss_kb"] if r]
    assert len(rss) >= 3, soak["rss_kb"]
    # Per-bump state is bounded (100 ids, node.max_tracks 128): RSS levels off rather than
    # growing with the samples sent; 64 MiB of headroom over the first sample.
    assert max(rss) - rss[0] < 64 * 1024, rss
    optimiser = [d for d in soak["diagnostics"] if d["name"] == OPTIMISER]
    assert int(optimiser[-1]["values"]["tracked_bumps"]) <= 101, optimiser[-1]


def test_soak_run_log_holds_every_received_sample(soak):
    from mcap.reader import make_reader

    optimiser = [d for d in soak["diagnostics"] if d["name"] == OPTIMISER]
    received = int(optimiser[-1]["values"]["detections"])
    assert received >= 0.95 * soak["sent"], (received, soak["sent"])
    logged = 0
    for path in soak["run_logs"]:
        with open(path, "rb") as f:
            for _, channel, _ in make_reader(f).iter_messages():
                logged += channel.topic == "/speed_bump"
    assert soak["run_logs"], "no run log"
    assert logged == received, (logged, received, soak["sent"])


@pytest.fixture(scope="module")
def restart(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("restart")
    return scenario(tmp, "restart", str(tmp / "runlogs"), timeout_s=120)


def test_restart_after_kill_9_warm_starts_from_the_previous_log(restart):
    assert restart["solved_before_kill"], restart["node_log"][-2000:]
    assert "warm-start cache: 1 solution(s) from the previous run's log" in restart["restart_log"], restart["restart_log"]
    got = [a for a in restart["advisories"] if a["bump_id"] == 2]
    assert got and got[0]["status"] != "REJECTED", (got, restart["restart_log"])
    assert got[0].get("warm_started"), (got[0], restart["restart_log"])
    assert restart["node_exit"] == 0, restart["node_exit"]

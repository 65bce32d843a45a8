"""The node's records on /rosout (rcl_interfaces/msg/Log), read with Cyclone DDS inside a
private network namespace (loopback only): a rejected detection's warning arrives with the
node's logger name and level, and is printed on stderr too; `--disable-stdout-logs` keeps
stderr empty while /rosout goes on, as in rcl; a namespaced node's logger name is dotted; the
warning for a parameter file with no section for the node reaches a reader that joins late."""

import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))


def rosout(tmp_path, *ros_args):
    log = tmp_path / "node.log"
    argv = [str(Path(__file__).with_name("scenario_rosout.py")), BINARY, str(log), *ros_args]
    result = run_scenario(argv, log, timeout_s=60)
    assert result["node_exit"] == 0, result["node_log"][-2000:]
    rejected = [r for r in result["rosout"] if "rejected bump 7" in r["msg"]]
    assert len(rejected) == 1, result["rosout"]
    return dict(rejected[0], all=result["rosout"]), result["node_log"]


def test_a_warning_goes_to_rosout_and_stderr(tmp_path):
    record, stderr = rosout(tmp_path)
    assert record["level"] == "WARN" and record["name"] == "speed_advisor", record
    assert "height" in record["msg"], record
    # Stamped with the time of the record (system time, as rcl stamps /rosout).
    assert abs(record["stamp"] - record["t"]) < 5.0, record
    assert f"[WARN] [speed_advisor]: {record['msg']}" in stderr, stderr[-2000:]


def test_disabled_stdout_logs_leave_rosout(tmp_path):
    record, stderr = rosout(tmp_path, "-r", "__ns:=/car", "--disable-stdout-logs")
    assert record["level"] == "WARN" and record["name"] == "car.speed_advisor", record
    assert stderr == "", stderr[-2000:]


def test_a_params_file_without_a_section_for_the_node_is_warned_of(tmp_path, monkeypatch):
    # rcl would apply nothing from it, silently; the node says so and names the file's keys.
    monkeypatch.setenv("ROSOUT_JOIN_AFTER_S", "7.5")
    params = tmp_path / "bus.yaml"
    params.write_text("bus:\n  speed_advisor:\n    ros__parameters:\n      node:\n        max_count: 3\n")
    record, stderr = rosout(tmp_path, "-r", "__ns:=/car", "--params-file", str(params))
    warning = (f"parameter file {params}: no section for the node /car/speed_advisor (its node keys: "
               "bus/speed_advisor); none of its values apply")
    assert f"[WARN] [car.speed_advisor]: {warning}" in stderr, stderr[-2000:]
    # On /rosout too, for a reader that joins 7.5 s after the start, when the node's writer has
    # dropped what a first reader acknowledged beyond its depth: it keeps 1000 records, as
    # rcl's does, not the last one only (ros2-client's depth 1; vendor/ros2-client/PATCH.md,
    # change 5).
    rosout_records = record["all"]
    early = [r for r in rosout_records if r["msg"] == warning]
    assert len(early) == 1 and early[0]["level"] == "WARN" and early[0]["name"] == "car.speed_advisor", \
        rosout_records

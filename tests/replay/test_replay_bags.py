"""Every bundled bag (bags/*.mcap) replays with --check through the binary; the replay is
deterministic; a replay with parameters that change the outcome fails the check clearly."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))
BAGS = sorted((ROOT / "bags").glob("*.mcap"))


def replay(*args, timeout=60):
    return subprocess.run([BIN, "replay", *map(str, args)], capture_output=True, text=True, timeout=timeout)


def test_there_are_bags():
    assert len(BAGS) >= 3, BAGS


@pytest.mark.parametrize("bag", BAGS, ids=[b.stem for b in BAGS])
def test_bag_replays_with_check(bag):
    r = replay(bag, "--check")
    assert r.returncode == 0, f"{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert "check: OK" in r.stdout, r.stdout[-1000:]
    # The table: the invalid detection's REJECTED row and optimised advice for fields 1 and 2.
    rows = [line.split() for line in r.stdout.splitlines()[2:] if line[:8].strip().replace(".", "").isdigit()]
    assert any(row[1] == "90" and row[3] == "REJECTED" for row in rows), r.stdout
    for bump_id in ("1", "2"):
        assert any(row[1] == bump_id and row[3] == "OPTIMAL" for row in rows), (bump_id, r.stdout)


def test_replay_is_deterministic():
    first, second = replay(BAGS[0]), replay(BAGS[0])
    assert first.returncode == 0, first.stderr
    assert first.stdout == second.stdout


def test_check_fails_with_one_line_per_mismatch():
    # A height limit below the fields' heights: the node advised them, the replay rejects them.
    r = replay(BAGS[0], "--check", "--ros-args", "-p", "node.max_height_m:=0.001")
    assert r.returncode == 1, r.stdout[-1000:]
    lines = [line for line in r.stderr.splitlines() if line.startswith("mismatch: ")]
    assert any(line.startswith("mismatch: bump 1: REJECTED advisories differ") for line in lines), r.stderr
    assert "check: FAILED" in r.stderr


def test_bad_tolerance_is_refused():
    r = replay(BAGS[0], "--check", "--tolerance", "-1")
    assert r.returncode != 0 and "--tolerance" in r.stderr, r.stderr


def test_unreadable_file_is_a_clear_error(tmp_path):
    stub = tmp_path / "x.mcap"
    stub.write_bytes(b"not mcap")
    r = replay(stub)
    assert r.returncode == 1 and "not an MCAP file" in r.stderr, r.stderr

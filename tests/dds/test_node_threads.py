"""The refinement's threads run `node.refinement_nice` nice steps below the node, the first
advice's at the node's own priority (Linux keeps a nice value per thread: /proc/PID/task/TID/stat).
The node runs inside a private network namespace (loopback only), bounded in time."""

import json
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rosdds import in_netns  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
BINARY = os.environ.get("SPEED_ADVISOR_BIN", str(ROOT / "target" / "release" / "speed-advisor"))

# Starts the node, waits (bounded) until both pools' threads exist, reads every thread's
# name and nice value, stops the node with SIGTERM; prints them as JSON.
SCENARIO = r"""
import json, os, sys, tempfile, time
here, binary, args = sys.argv[1], sys.argv[2], sys.argv[3:]
sys.path.insert(0, here)
from rosdds import start_node, stop_node
log = os.path.join(tempfile.mkdtemp(prefix="node_threads_"), "node.log")
node = start_node(binary, ["-p", "node.log_directory:=", *args], log)

def threads():
    out = {}
    for tid in os.listdir(f"/proc/{node.pid}/task"):
        try:
            stat = open(f"/proc/{node.pid}/task/{tid}/stat").read()
        except OSError:
            continue
        # The name is in parentheses and may hold spaces; the fields after it are split.
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        nice = int(stat[stat.rindex(")") + 2:].split()[16])
        out[tid] = (name, nice)
    return out

deadline = time.monotonic() + 20
seen = {}
while time.monotonic() < deadline and node.poll() is None:
    seen = threads()
    names = [n for n, _ in seen.values()]
    # Each pool's start handler has run once its thread shows the lowered value, so wait a
    # moment after both pools' threads appear.
    if any(n.startswith("refine-pool-") for n in names) and any(n.startswith("first-pool-") for n in names):
        time.sleep(0.5)
        seen = threads()
        break
    time.sleep(0.1)
main_nice = seen.get(str(node.pid), (None, None))[1]
code = stop_node(node, timeout_s=20)
print(json.dumps({"exit": code, "main_nice": main_nice, "threads": list(seen.values()), "log": open(log).read()[-2000:]}))
"""


def node_threads(*args):
    proc = in_netns([sys.executable, "-c", SCENARIO, str(HERE), BINARY, *args], timeout_s=60)
    assert proc.stdout.strip(), proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["exit"] == 0, result
    return result


@pytest.mark.parametrize("args, steps", [([], 10), (["-p", "node.refinement_nice:=3"], 3), (["-p", "node.refinement_nice:=0"], 0)])
def test_refinement_runs_below_the_node(args, steps):
    result = node_threads(*args)
    base = result["main_nice"]
    assert base is not None, result
    by_pool = {}
    for name, nice in result["threads"]:
        for pool in ("refine-pool-", "first-pool-"):
            if name.startswith(pool):
                by_pool.setdefault(pool, []).append(nice)
    # One thread per core in each pool.
    assert len(by_pool.get("refine-pool-", [])) == len(os.sched_getaffinity(0)), result
    assert len(by_pool.get("first-pool-", [])) == len(os.sched_getaffinity(0)), result
    assert by_pool["refine-pool-"] == [min(base + steps, 19)] * len(os.sched_getaffinity(0)), result
    assert by_pool["first-pool-"] == [base] * len(os.sched_getaffinity(0)), result
    # Every other thread (DDS, tokio, the workers themselves) stays at the node's value.
    others = [nice for name, nice in result["threads"] if not name.startswith(("refine-pool-", "first-pool-"))]
    assert others and set(others) == {base}, result

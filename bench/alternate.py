"""Compares builds of one command on a shared machine: runs `BINARY ARG...` for each binary in
turn, for several rounds, so that a change in the machine's speed falls on every binary alike,
and prints a markdown table: each binary's CPU time (user + system, from the kernel's own
accounting of the finished child) and wall time per round, its median CPU time, that median over the
first binary's, and whether its standard output was, in every round, byte for byte the first
binary's first one once the parts matching `--ignore` (by default the JSON field `elapsed_s`)
are dropped.

    usage: python3 bench/alternate.py [--rounds N] [--ignore REGEX] [LABEL=]BINARY... -- ARG...
    e.g.   python3 bench/alternate.py main=/tmp/sa-main fma=/tmp/sa-fma -- optimize \\
               --objective paper --shape trapezoid --seed 1 \\
               --params-file params/paper-bounds.yaml --generations 8 --json

Every run is bounded by `--timeout` seconds (default 600)."""

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import time

parser = argparse.ArgumentParser()
parser.add_argument("--rounds", type=int, default=4)
parser.add_argument("--ignore", default=r'"elapsed_s":[^,}]*',
                    help="regular expression for output that may differ (a time)")
parser.add_argument("--timeout", type=float, default=600.0)
parser.add_argument("rest", nargs=argparse.REMAINDER)
args = parser.parse_args()
if "--" not in args.rest:
    sys.exit("usage: alternate.py [--rounds N] [--ignore REGEX] [LABEL=]BINARY... -- ARG...")
split = args.rest.index("--")
binaries, command_args = args.rest[:split], args.rest[split + 1:]
if not binaries or args.rounds < 1:
    sys.exit("give at least one binary and one round")
builds = []
for spec in binaries:
    label, _, path = spec.rpartition("=")
    builds.append((label or os.path.basename(path), path))


def run_once(path):
    """CPU seconds, wall seconds and standard output of one run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.monotonic()
    try:
        done = subprocess.run([path, *command_args], stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        sys.exit(f"{path} ran longer than {args.timeout} s")
    wall = time.monotonic() - start
    if done.returncode != 0:
        sys.exit(f"{path} failed with status {done.returncode}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall, re.sub(args.ignore, "", done.stdout.decode())


cpu = {label: [] for label, _ in builds}
wall = {label: [] for label, _ in builds}
outputs = {label: [] for label, _ in builds}
for _ in range(args.rounds):
    for label, path in builds:
        c, w, text = run_once(path)
        cpu[label].append(c)
        wall[label].append(w)
        outputs[label].append(text)

first = builds[0][0]
reference = statistics.median(cpu[first])
print(f"Command: `BINARY {' '.join(command_args)}`, {args.rounds} rounds, binaries in turn.\n")
print("| build | CPU s per round | wall s per round | median CPU s | vs " + first + " | output |")
print("|---|---|---|---|---|---|")
for label, _ in builds:
    median = statistics.median(cpu[label])
    same = "the same" if set(outputs[label]) == {outputs[first][0]} else "differs"
    print(f"| {label} | {' / '.join(f'{c:.2f}' for c in cpu[label])} "
          f"| {' / '.join(f'{w:.2f}' for w in wall[label])} | {median:.2f} "
          f"| {median / reference:.3f} | {same} |")

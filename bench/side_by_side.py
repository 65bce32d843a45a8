#!/usr/bin/env python3
"""Side-by-side benchmark: the Rust core against the Python peer (bench/peer/halfcar.py, the
same MODEL.md in NumPy, vectorised over the population) on the same operating points.

Runs `cargo bench --bench population` for each problem, runs the peer on the points it
used, checks that every rms metric agrees within 0.5 % (and, when the bench's JSON reports
them per point as `comfort` and `safety` in the layout of `evaluate --json`, the comfort and
safety figures too: per seat MTVV, VDV, rms, crest factor, the worst MTVV, the least tyre
load ratios and largest deflections), and prints Markdown tables: the
paths compared (ns per RK4 step per antibody, median of --repeats), and how the cost grows
with horizon, population and bump count.

    python3 bench/side_by_side.py [--repeats 3] [--peer-horizon 120] [--quick]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench" / "peer"))
import halfcar  # noqa: E402


def rust(population, horizon, count=0, shape="trapezoid", repeats=3, skip_baseline=False):
    cmd = ["cargo", "bench", "-q", "--bench", "population", "--", "--population", str(population),
           "--horizon", str(horizon), "--count", str(count), "--shape", shape, "--repeats", str(repeats)]
    if skip_baseline:
        cmd.append("--skip-baseline")
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def peer(result, repeats):
    road = halfcar.Road(shape=result["shape"], count=result["count"])
    pts = np.array(result["points"])
    times = []
    res = None
    for _ in range(repeats):
        start = time.perf_counter()
        res = halfcar.simulate_rk4(road, pts[:, 0], pts[:, 1], pts[:, 2], horizon=result["horizon_s"])
        times.append(time.perf_counter() - start)
    return float(np.median(times)), res


def agreement(result, peer_res):
    keys = ["body_displacement_m", "deflection_front_m", "deflection_rear_m", "tyre_load_front_n",
            "tyre_load_rear_n", "body_acceleration_mps2"]
    worst = 0.0
    for i, rms in enumerate(result["rms"]):
        for k, key in enumerate(keys):
            ours, theirs = rms[key], float(peer_res.rms[k, i])
            worst = max(worst, abs(ours - theirs) / max(abs(theirs), 1e-300))
    return worst


# comfort / safety figures of `evaluate --json` and the peer's arrays they correspond to
SEAT_FIGURES = (("mtvv_mps2", "mtvv"), ("vdv_mps1_75", "vdv"), ("rms_mps2", "rms"), ("crest_factor", "crest"))
SAFETY_FIGURES = (("min_tyre_load_ratio_front", "min_tyre_ratio", 0), ("min_tyre_load_ratio_rear", "min_tyre_ratio", 1),
                  ("max_deflection_front_m", "max_deflection", 0), ("max_deflection_rear_m", "max_deflection", 1))
RATIO_ABS_TOL = 5e-3  # a lifted wheel's ratio is 0: compare ratios with 0.5 % of the static load absolute


def comfort_agreement(result, peer_res):
    """Largest relative difference of any comfort or safety figure, or None when the Rust
    bench does not report them (keys `comfort` and `safety`, one entry per point)."""
    comfort, safety = result.get("comfort"), result.get("safety")
    if not comfort or not safety:
        return None
    worst = 0.0

    def diff(ours, theirs, abs_tol=0.0):
        gap = abs(float(ours) - float(theirs))
        return 0.0 if gap <= abs_tol else gap / max(abs(float(theirs)), abs(float(ours)), 1e-300)

    for i, (c, sf) in enumerate(zip(comfort, safety)):
        for k, seat in enumerate(c["seats"]):
            for key, name in SEAT_FIGURES:
                worst = max(worst, diff(seat[key], peer_res.comfort[name][k, i]))
        worst = max(worst, diff(c["worst_mtvv_mps2"], peer_res.comfort["mtvv"][:, i].max()))
        for key, name, axle in SAFETY_FIGURES:
            abs_tol = RATIO_ABS_TOL if "ratio" in key else 0.0
            worst = max(worst, diff(sf[key], getattr(peer_res, name)[axle, i], abs_tol))
    return worst


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--peer-horizon", type=float, default=120.0, help="horizon of the peer comparison (s)")
    ap.add_argument("--quick", action="store_true", help="small problems only (a smoke run)")
    args = ap.parse_args()
    r = args.repeats
    print(f"machine: {os.cpu_count()} cores, {cpu_model()}; repeats {r} (median)\n")

    h = 10.0 if args.quick else args.peer_horizon
    main_res = rust(30, h, repeats=r)
    peer_s, peer_res = peer(main_res, max(1, r if h <= 30 else 1))
    worst = agreement(main_res, peer_res)
    worst_comfort = comfort_agreement(main_res, peer_res)
    steps = main_res["steps_total"]
    ns = main_res["ns_per_step_per_antibody"]
    print(f"### Paths on one problem: 30 random antibodies, unbounded trapezoid field, {h:g} s horizon, dt 1 ms\n")
    print("| path | threads | ns per RK4 step per antibody | ratio to Rust baseline |")
    print("|---|---|---|---|")
    base = ns["baseline_1thread"]
    rows = [("Python peer: NumPy RK4 vectorised over the population", 1, peer_s * 1e9 / steps),
            ("Rust straightforward scalar (powf, libm)", 1, base),
            ("Rust core, scalar", 1, ns["core_scalar_1thread"]),
            ("Rust core, 8-lane batch", 1, ns["core_batch_1thread"]),
            ("Rust core, 8-lane batch", 2, ns["core_batch_2threads"])]
    for name, threads, value in rows:
        print(f"| {name} | {threads} | {value:.1f} | {base / value:.2f}x |")
    print(f"\nAgreement with the peer: largest relative difference of any rms metric {worst:.2e} (limit 5e-3).")
    if worst_comfort is None:
        print("Comfort and safety figures: not in the Rust bench's output, not compared.")
    else:
        print(f"Comfort and safety figures (per seat MTVV, VDV, rms, crest factor; tyre load ratios, deflections): "
              f"largest relative difference {worst_comfort:.2e} (limit 5e-3).")
    print(f"Two-thread scaling of the batch path: {main_res['two_thread_scaling']:.2f}x.\n")
    if worst > 5e-3 or (worst_comfort is not None and worst_comfort > 5e-3):
        print("DISAGREEMENT with the peer above 0.5 %", file=sys.stderr)
        sys.exit(1)

    sweeps = {
        "horizon (s)": [("horizon", v) for v in ([5, 10] if args.quick else [10, 30, 60, 120])],
        "population": [("population", v) for v in ([8, 16] if args.quick else [8, 30, 120])],
        "bump count (counted field, wall time is per crossing)": [("count", v) for v in ([1, 6] if args.quick else [1, 6, 24])],
    }
    for title, cases in sweeps.items():
        print(f"### Cost against {title}: Rust core, 8-lane batch, 2 threads\n")
        print("| value | antibody-steps | wall (ms) | ns per step per antibody |")
        print("|---|---|---|---|")
        for key, value in cases:
            kw = {"population": 30, "horizon": 10.0 if args.quick else 30.0, "repeats": r, "skip_baseline": True}
            kw[key] = value
            res = rust(**kw)
            print(f"| {value} | {res['steps_total']} | {res['wall_s']['core_batch_2threads'] * 1e3:.1f} | "
                  f"{res['ns_per_step_per_antibody']['core_batch_2threads']:.1f} |")
        print()


if __name__ == "__main__":
    main()

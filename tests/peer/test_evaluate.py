"""Cross-check of the Rust `speed-advisor evaluate` against the independent Python peer
(bench/peer/halfcar.py), plus self-checks of the peer itself.

    SPEED_ADVISOR_BIN=target/release/speed-advisor python -m pytest -p no:cacheprovider tests/peer/test_evaluate.py

Without SPEED_ADVISOR_BIN the tests that need the Rust binary are skipped; the peer's
self-checks still run. The comfort and safety cross-checks (docs/model.md "Two objectives")
run when the binary's `evaluate` has `--objective`, and are skipped otherwise. Runtime:
roughly 30-60 s on 2 cores (the peer's simulations dominate; each road is simulated once for
all its operating points and shared by the tests).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "bench" / "peer"))

import halfcar  # noqa: E402

REL_TOL = 5e-3  # 0.5 %
SHAPES = ("trapezoid", "half_sine", "rectangular")
# (label, count, horizon): a counted field and an unbounded one on a short horizon
FIELDS = (("counted", 6, None), ("unbounded", 0, 20.0))
SPEEDS = (3.0, 11.1, 16.0)
DAMPINGS = ((500.0, 500.0), (1500.0, 900.0))
OPERATING_POINTS = [(v, cf, cr) for v in SPEEDS for cf, cr in DAMPINGS]


def relative_error(a: float, b: float) -> float:
    scale = max(abs(a), abs(b))
    return 0.0 if scale == 0.0 else abs(a - b) / scale


# ---------------------------------------------------------------------------------------
# the Rust binary
# ---------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def rust_bin() -> str:
    path = os.environ.get("SPEED_ADVISOR_BIN")
    if not path:
        pytest.skip("SPEED_ADVISOR_BIN is not set: set it to the speed-advisor binary "
                    "(e.g. target/release/speed-advisor) to cross-check it against the peer")
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        pytest.fail(f"SPEED_ADVISOR_BIN={path!r} is not an executable file")
    return path


def road_args(shape: str, count: int, horizon: float | None) -> list[str]:
    args = ["--shape", shape, "--height", "0.015", "--width", "0.5", "--spacing", "0.5",
            "--count", str(count), "--unevenness-amplitude", "0.001", "--unevenness-wavelength", "2.0"]
    if horizon is not None:
        args += ["--horizon", repr(horizon)]
    return args


def run_rust(binary: str, args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([binary, "evaluate", *args], capture_output=True, text=True, timeout=120)


# ---------------------------------------------------------------------------------------
# the peer, one vectorised call per road (all operating points + the reference at once)
# ---------------------------------------------------------------------------------------

_peer_cache: dict = {}


def peer_results(shape: str, count: int, horizon: float | None) -> dict:
    key = (shape, count, horizon)
    if key not in _peer_cache:
        road = halfcar.Road(shape=shape, height=0.015, width=0.5, spacing=0.5, count=count,
                            unevenness_amplitude=0.001, unevenness_wavelength=2.0)
        speed, C_f, C_r = (np.array(col) for col in zip(*OPERATING_POINTS))
        kwargs = {} if horizon is None else {"horizon": horizon}
        _peer_cache[key] = halfcar.evaluate_population(road, speed, C_f, C_r, **kwargs)
    return _peer_cache[key]


TOP_KEYS = {"road", "speed_mps", "damping_front_ns_per_m", "damping_rear_ns_per_m", "window_s", "rms",
            "wheel_lift", "objective", "affinity"}
# the keys the comfort objective adds (docs/model.md "Two objectives"); every TOP_KEYS stays
COMFORT_TOP_KEYS = {"objective_mode", "paper_objective", "comfort", "safety", "violation", "feasible"}
ROAD_KEYS = {"shape", "height_m", "width_m", "spacing_m", "ramp_m", "count", "unevenness_amplitude_m",
             "unevenness_wavelength_m"}


@pytest.mark.parametrize("field", FIELDS, ids=[f[0] for f in FIELDS])
@pytest.mark.parametrize("shape", SHAPES)
def test_rust_matches_peer(rust_bin, shape, field):
    _, count, horizon = field
    peer = peer_results(shape, count, horizon)
    failures = []
    for i, (v, cf, cr) in enumerate(OPERATING_POINTS):
        args = road_args(shape, count, horizon) + ["--speed", repr(v), "--damping-front", repr(cf),
                                                   "--damping-rear", repr(cr), "--json"]
        proc = run_rust(rust_bin, args)
        assert proc.returncode == 0, f"{' '.join(args)}: exit {proc.returncode}: {proc.stderr.strip()}"
        doc = json.loads(proc.stdout)
        label = f"{shape}/{field[0]} v={v} C={cf:g}/{cr:g}"
        assert TOP_KEYS <= set(doc) <= TOP_KEYS | COMFORT_TOP_KEYS, f"{label}: JSON keys {sorted(doc)}"
        assert set(doc["road"]) == ROAD_KEYS, f"{label}: road keys {sorted(doc['road'])}"
        assert set(doc["rms"]) == set(halfcar.METRICS), f"{label}: rms keys {sorted(doc['rms'])}"
        if not relative_error(float(doc["window_s"]), float(peer["window"][i])) <= 1e-12:
            failures.append(f"{label} window_s: rust {doc['window_s']} peer {peer['window'][i]}")
        for m, name in enumerate(halfcar.METRICS):
            rust_value, peer_value = float(doc["rms"][name]), float(peer["rms"][m, i])
            err = relative_error(rust_value, peer_value)
            if not err <= REL_TOL:
                failures.append(f"{label} {name}: rust {rust_value:.6g} peer {peer_value:.6g} ({err:.2%})")
        # Eq. 19's F: `objective` before the comfort objective, `paper_objective` since
        rust_F, peer_F = float(doc.get("paper_objective", doc["objective"])), float(peer["objective"][i])
        if not relative_error(rust_F, peer_F) <= REL_TOL:
            failures.append(f"{label} objective: rust {rust_F:.6g} peer {peer_F:.6g} "
                            f"({relative_error(rust_F, peer_F):.2%})")
        if bool(doc["wheel_lift"]) != bool(peer["wheel_lift"][i]):
            failures.append(f"{label} wheel_lift: rust {doc['wheel_lift']} peer {bool(peer['wheel_lift'][i])}")
    assert not failures, "Rust and peer disagree:\n" + "\n".join(failures)


GOOD_ARGS = {"--shape": "trapezoid", "--height": "0.015", "--count": "6", "--speed": "11.1",
             "--damping-front": "500", "--damping-rear": "500"}


@pytest.mark.parametrize("flag,value,name", [
    ("--height", "-0.01", "height"),
    ("--speed", "0", "speed"),
    ("--shape", "triangle", "shape"),
    ("--height", "NaN", "height"),
], ids=["negative-height", "zero-speed", "unknown-shape", "nan-height"])
def test_rust_rejects_bad_arguments(rust_bin, flag, value, name):
    args = []
    for key, good in GOOD_ARGS.items():
        # --flag=value so that a negative number is not mistaken for an option
        args.append(f"{key}={value if key == flag else good}")
    args.append("--json")
    proc = run_rust(rust_bin, args)
    assert proc.returncode != 0, f"{' '.join(args)} was accepted: {proc.stdout.strip()[:200]}"
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected a one-line error on stderr, got {len(lines)} lines:\n{proc.stderr}"
    assert name in lines[0].lower(), f"stderr does not mention {name!r}: {lines[0]!r}"


# ---------------------------------------------------------------------------------------
# comfort and safety figures, the comfort objective J (docs/model.md "Two objectives")
# ---------------------------------------------------------------------------------------

# values that are 0 at a lifted wheel or a feasible point are compared with an absolute
# tolerance as well: 0.5 % of the static load for a tyre load ratio, 0.005 for V
ABS_TOL = {"ratio": 5e-3, "violation": 5e-3}
EXPLICIT_BOUNDS = (2.0, 15.0)  # --speed-min, --speed-max (m/s), not the defaults


@pytest.fixture(scope="session")
def comfort_bin(rust_bin) -> str:
    proc = subprocess.run([rust_bin, "evaluate", "--help"], capture_output=True, text=True, timeout=30)
    if "--objective" not in proc.stdout + proc.stderr:
        pytest.skip(f"{rust_bin} evaluate has no --objective yet: the comfort cross-check needs it")
    return rust_bin


def close(a, b, abs_tol: float = 0.0) -> bool:
    return abs(a - b) <= abs_tol or relative_error(a, b) <= REL_TOL


def compare_comfort(doc: dict, peer: dict, i: int, label: str, *, mode: str, bounds, limits) -> list[str]:
    """Every comfort and safety figure, V, feasibility and the objectives of one Rust document
    against member i of the peer's results (J recomputed for the bounds in force)."""
    failures = []

    def check(name, rust_value, peer_value, abs_tol=0.0):
        if rust_value is None or not close(float(rust_value), float(peer_value), abs_tol):
            failures.append(f"{label} {name}: rust {rust_value} peer {float(peer_value):.6g}")

    missing = COMFORT_TOP_KEYS - set(doc)
    if missing:
        return [f"{label}: JSON lacks {sorted(missing)}"]
    if doc["objective_mode"] != mode:
        failures.append(f"{label} objective_mode: rust {doc['objective_mode']!r}, expected {mode!r}")
    seats = doc["comfort"]["seats"]
    positions = [float(s["position_m"]) for s in seats]
    if positions != [float(p) for p in peer["seats_m"]]:
        return failures + [f"{label} seat positions: rust {positions} peer {peer['seats_m'].tolist()}"]
    for k, seat in enumerate(seats):
        for key, peer_key in (("mtvv_mps2", "mtvv"), ("vdv_mps1_75", "vdv"), ("rms_mps2", "seat_rms"),
                              ("crest_factor", "crest")):
            check(f"seat {positions[k]:+g} {key}", seat.get(key), peer[peer_key][k, i])
    check("worst_mtvv_mps2", doc["comfort"]["worst_mtvv_mps2"], peer["worst_mtvv"][i])
    if "worst_vdv_mps1_75" in doc["comfort"]:  # reported by the Rust side beyond the brief's keys
        check("worst_vdv_mps1_75", doc["comfort"]["worst_vdv_mps1_75"], peer["vdv"][:, i].max())
    safety = doc["safety"]
    for axle, name in enumerate(("front", "rear")):
        check(f"min_tyre_load_ratio_{name}", safety.get(f"min_tyre_load_ratio_{name}"),
              peer["min_tyre_ratio"][axle, i], ABS_TOL["ratio"])
        check(f"max_deflection_{name}_m", safety.get(f"max_deflection_{name}_m"), peer["max_deflection"][axle, i])
    V = float(peer["violation"][i])
    if not close(float(doc["violation"]), V, ABS_TOL["violation"]):
        # say which reading of "the terms over both axles" the Rust value matches
        worst_axle = float(halfcar.violation(peer["worst_mtvv"][i:i + 1],
                                             peer["min_tyre_ratio"][:, i:i + 1].min(axis=0, keepdims=True),
                                             peer["max_deflection"][:, i:i + 1].max(axis=0, keepdims=True),
                                             limits)[0])
        failures.append(f"{label} violation: rust {doc['violation']} peer {V:.6g} (sum over axles; "
                        f"the worst axle alone gives {worst_axle:.6g})")
    if bool(doc["feasible"]) != bool(peer["feasible"][i]):
        failures.append(f"{label} feasible: rust {doc['feasible']} peer {bool(peer['feasible'][i])}")
    J, _ = halfcar.comfort_objective(peer["speed"][i], peer["worst_mtvv"][i], V, bounds[0], bounds[1], limits)
    F = float(peer["objective"][i])
    check("paper_objective", doc["paper_objective"], F)
    check("objective", doc["objective"], float(J) if mode == "comfort" else F)
    return failures


def run_json(binary: str, args: list[str], label: str) -> dict:
    proc = run_rust(binary, args + ["--json"])
    assert proc.returncode == 0, f"{label}: {' '.join(args)}: exit {proc.returncode}: {proc.stderr.strip()}"
    return json.loads(proc.stdout)


@pytest.mark.parametrize("field", FIELDS, ids=[f[0] for f in FIELDS])
@pytest.mark.parametrize("shape", SHAPES)
def test_rust_comfort_matches_peer(comfort_bin, shape, field):
    """Per operating point: the default invocation (comfort mode, J over the default bounds
    5-60 km/h) and comfort mode with explicit --speed-min/--speed-max; on the first point the
    paper mode too (objective = F, the same comfort figures)."""
    _, count, horizon = field
    peer = peer_results(shape, count, horizon)
    limits = halfcar.Limits()
    default_bounds = (halfcar.DEFAULT_SPEED_MIN_MPS, halfcar.DEFAULT_SPEED_MAX_MPS)
    failures = []
    for i, (v, cf, cr) in enumerate(OPERATING_POINTS):
        base = road_args(shape, count, horizon) + ["--speed", repr(v), "--damping-front", repr(cf),
                                                   "--damping-rear", repr(cr)]
        label = f"{shape}/{field[0]} v={v} C={cf:g}/{cr:g}"
        doc = run_json(comfort_bin, base, label)
        failures += compare_comfort(doc, peer, i, f"{label} default", mode="comfort", bounds=default_bounds,
                                    limits=limits)
        lo, hi = EXPLICIT_BOUNDS
        doc = run_json(comfort_bin, base + ["--objective", "comfort", "--speed-min", repr(lo), "--speed-max", repr(hi)],
                       label)
        failures += compare_comfort(doc, peer, i, f"{label} bounds {lo:g}-{hi:g}", mode="comfort", bounds=(lo, hi),
                                    limits=limits)
        if i == 0:
            doc = run_json(comfort_bin, base + ["--objective", "paper"], label)
            failures += compare_comfort(doc, peer, i, f"{label} paper", mode="paper", bounds=default_bounds,
                                        limits=limits)
    assert not failures, "Rust and peer disagree:\n" + "\n".join(failures)


def test_cross_check_covers_lift_and_both_feasibilities():
    """The operating points of the comfort cross-check include lifted wheels (tyre ratio 0)
    and both feasible and infeasible points (on peer results that the cross-check computes
    anyway: run only with the binary)."""
    if not os.environ.get("SPEED_ADVISOR_BIN"):
        pytest.skip("only meaningful with the cross-check (SPEED_ADVISOR_BIN unset)")
    lifted = feasible = infeasible = 0
    for shape in SHAPES:
        for _, count, horizon in FIELDS:
            peer = peer_results(shape, count, horizon)
            lifted += int(np.sum(peer["min_tyre_ratio"].min(axis=0) == 0.0))
            feasible += int(np.sum(peer["feasible"]))
            infeasible += int(np.sum(~peer["feasible"]))
    assert lifted >= 3 and feasible >= 3 and infeasible >= 3, (lifted, feasible, infeasible)


PARAMS_SEATS = (0.45, -0.3, -1.2)
PARAMS_LIMITS = halfcar.Limits(mtvv_mps2=3.5, min_tyre_load_ratio=0.3, max_deflection_m=0.02)
PARAMS_BOUNDS = (2.5, 13.0)  # bounds.speed_min_mps, bounds.speed_max_mps: J's v_lo, v_hi by default
PARAMS_POINTS = [(4.0, 1800.0, 1800.0), (7.0, 1000.0, 600.0), (10.0, 2000.0, 300.0), (13.0, 400.0, 1900.0)]


def write_params(path: Path, *, mtvv_limit: float = PARAMS_LIMITS.mtvv_mps2) -> Path:
    seats = ", ".join(repr(p) for p in PARAMS_SEATS)
    path.write_text(
        "speed_advisor:\n"
        "  ros__parameters:\n"
        "    bounds:\n"
        f"      speed_min_mps: {PARAMS_BOUNDS[0]!r}\n"
        f"      speed_max_mps: {PARAMS_BOUNDS[1]!r}\n"
        "    comfort:\n"
        f"      seat_positions_m: [{seats}]\n"
        f"      mtvv_limit_mps2: {mtvv_limit!r}\n"
        "    safety:\n"
        f"      min_tyre_load_ratio: {PARAMS_LIMITS.min_tyre_load_ratio!r}\n"
        f"      max_deflection_m: {PARAMS_LIMITS.max_deflection_m!r}\n")
    return path


def test_rust_comfort_params_file_matches_peer(comfort_bin, tmp_path):
    """Three seats, other limits and other speed bounds from a params file: a feasible
    point, and points that break the comfort, tyre load and deflection limits."""
    road = halfcar.Road(shape="half_sine", count=6)
    speed, C_f, C_r = (np.array(col) for col in zip(*PARAMS_POINTS))
    peer = halfcar.evaluate_population(road, speed, C_f, C_r, seats_m=PARAMS_SEATS, limits=PARAMS_LIMITS,
                                       speed_min=PARAMS_BOUNDS[0], speed_max=PARAMS_BOUNDS[1])
    # the points cover what they are meant to (on the peer): one feasible, each limit broken
    assert peer["feasible"].sum() == 1
    assert np.any(peer["worst_mtvv"] > PARAMS_LIMITS.mtvv_mps2)
    assert np.any(peer["min_tyre_ratio"] < PARAMS_LIMITS.min_tyre_load_ratio)
    assert np.any(peer["max_deflection"] > PARAMS_LIMITS.max_deflection_m)
    params = write_params(tmp_path / "comfort.yaml")
    failures = []
    for i, (v, cf, cr) in enumerate(PARAMS_POINTS):
        label = f"params file: half_sine/counted v={v} C={cf:g}/{cr:g}"
        args = road_args("half_sine", 6, None) + ["--speed", repr(v), "--damping-front", repr(cf),
                                                  "--damping-rear", repr(cr), "--params-file", str(params)]
        doc = run_json(comfort_bin, args, label)
        failures += compare_comfort(doc, peer, i, label, mode="comfort", bounds=PARAMS_BOUNDS, limits=PARAMS_LIMITS)
    assert not failures, "Rust and peer disagree:\n" + "\n".join(failures)


@pytest.mark.parametrize("flag,value,name", [
    ("--objective", "fastest", "objective"),
    ("--speed-min", "-1", "speed-min"),
    ("--speed-max", "NaN", "speed-max"),
], ids=["unknown-objective", "negative-speed-min", "nan-speed-max"])
def test_rust_rejects_bad_comfort_arguments(comfort_bin, flag, value, name):
    args = [f"{key}={good}" for key, good in GOOD_ARGS.items()] + [f"{flag}={value}", "--json"]
    proc = run_rust(comfort_bin, args)
    assert proc.returncode != 0, f"{' '.join(args)} was accepted: {proc.stdout.strip()[:200]}"
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected a one-line error on stderr, got {len(lines)} lines:\n{proc.stderr}"
    assert name in lines[0].lower(), f"stderr does not mention {name!r}: {lines[0]!r}"


def test_rust_rejects_a_bad_comfort_limit_in_params_file(comfort_bin, tmp_path):
    params = write_params(tmp_path / "bad.yaml", mtvv_limit=-1.0)
    args = [f"{key}={good}" for key, good in GOOD_ARGS.items()] + ["--params-file", str(params), "--json"]
    proc = run_rust(comfort_bin, args)
    assert proc.returncode != 0, f"a negative comfort.mtvv_limit_mps2 was accepted: {proc.stdout.strip()[:200]}"
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "mtvv_limit_mps2" in lines[0], proc.stderr


# ---------------------------------------------------------------------------------------
# self-checks of the peer (no Rust needed)
# ---------------------------------------------------------------------------------------


def test_comfort_comparison_detects_disagreement():
    """The cross-check's comparison accepts the peer's own document and reports a 1 %
    change of any figure, a flipped feasibility, a wrong mode or a missing key."""
    import copy

    road = halfcar.Road(shape="trapezoid", count=1)
    peer = halfcar.evaluate_population(road, 8.0, 900.0, 700.0, settle=0.2)
    doc = halfcar.evaluate(road, 8.0, 900.0, 700.0, settle=0.2)
    kwargs = dict(mode="comfort", bounds=(halfcar.DEFAULT_SPEED_MIN_MPS, halfcar.DEFAULT_SPEED_MAX_MPS),
                  limits=halfcar.Limits())
    assert compare_comfort(doc, peer, 0, "peer", **kwargs) == []

    def perturbed(path, change):
        bad = copy.deepcopy(doc)
        node = bad
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = change(node[path[-1]])
        return compare_comfort(bad, peer, 0, "peer", **kwargs)

    paths = [("comfort", "seats", k, key) for k in range(2)
             for key in ("mtvv_mps2", "vdv_mps1_75", "rms_mps2", "crest_factor")]
    paths += [("comfort", "worst_mtvv_mps2"), ("objective",), ("paper_objective",)]
    paths += [("safety", key) for key in doc["safety"] if "ratio" not in key]
    for path in paths:
        assert perturbed(path, lambda x: x * 1.01), path
        assert not perturbed(path, lambda x: x * 1.001), path
    for path in [("safety", key) for key in doc["safety"] if "ratio" in key]:
        assert perturbed(path, lambda x: x + 0.01), path  # ratios: absolute 0.005 (or 0.5 %)
        assert not perturbed(path, lambda x: x + 0.001), path
    assert perturbed(("violation",), lambda x: x + 0.01)
    assert perturbed(("feasible",), lambda x: not x)
    assert perturbed(("objective_mode",), lambda x: "paper")
    assert perturbed(("comfort", "seats", 1, "position_m"), lambda x: x + 0.1)
    missing = copy.deepcopy(doc)
    del missing["safety"]
    assert compare_comfort(missing, peer, 0, "peer", **kwargs)


def test_peer_static_compressions():
    st = halfcar.static_compressions()
    expected = (0.066774, 0.066782, 0.035685, 0.030493)  # docs/model.md, rounded to 1e-6
    got = (st.front_spring, st.rear_spring, st.front_tyre, st.rear_tyre)
    for g, e in zip(got, expected):
        assert abs(g - e) <= 1e-6 / 2 + 1e-12, (got, expected)
    veh = halfcar.DEFAULT_VEHICLE
    assert halfcar.spring_force(st.front_tyre, veh.k_f1, veh.n_f1) == pytest.approx(veh.static_tyre_load_front,
                                                                                    rel=1e-12)


def test_peer_flat_road_stays_at_rest():
    road = halfcar.Road(height=0.0, unevenness_amplitude=0.0, count=0)
    res = halfcar.simulate_rk4(road, [3.0, 16.0], [500.0, 1500.0], [500.0, 900.0], horizon=2.0)
    assert np.all(res.rms < 1e-9), res.rms
    assert not res.wheel_lift.any()


def test_peer_rk4_matches_solve_ivp():
    road = halfcar.Road(shape="trapezoid", count=3)
    rk4 = halfcar.simulate_rk4(road, 11.1, 1500.0, 900.0)
    ivp = halfcar.simulate_solve_ivp(road, 11.1, 1500.0, 900.0)
    assert rk4.samples[0] == ivp.samples[0]
    for m, name in enumerate(halfcar.METRICS):
        assert relative_error(rk4.rms[m, 0], ivp.rms[m, 0]) <= REL_TOL, (name, rk4.rms[m, 0], ivp.rms[m, 0])
    assert rk4.wheel_lift[0] == ivp.wheel_lift[0]


def test_peer_rk4_converges_in_dt():
    # dt = 1 ms vs 0.25 ms on the same window (same sample instants t = k * 1 ms are a subset)
    road = halfcar.Road(shape="half_sine", count=3)
    coarse = halfcar.simulate_rk4(road, [3.0, 16.0], [500.0, 1500.0], [500.0, 900.0], dt=1e-3)
    fine = halfcar.simulate_rk4(road, [3.0, 16.0], [500.0, 1500.0], [500.0, 900.0], dt=2.5e-4)
    err = np.abs(coarse.rms - fine.rms) / np.maximum(np.abs(fine.rms), 1e-300)
    assert np.all(err <= REL_TOL), err


def test_peer_conserves_energy_without_damping():
    """Undamped, flat road, released from a deflected state: the total energy (kinetic +
    spring potentials + gravity) is conserved up to RK4's own dissipation, which must be
    tiny and shrink like dt^5 (global) when the step is halved."""
    veh = halfcar.Vehicle(c_f1=0.0, c_r1=0.0)
    road = halfcar.Road(height=0.0, unevenness_amplitude=0.0)
    x0 = np.array([0.01, 0.0, 0.005, 0.0, 0.002, 0.0, -0.001, 0.0])
    st = halfcar.static_compressions(veh)

    def potential(compression, k, n):  # integral of the spring law from 0
        return 100.0 ** (n - 1) * k * compression ** (n + 1) / (n + 1)

    def energy_drift(dt):
        _, _, states = halfcar.simulate_rk4(road, 10.0, 0.0, 0.0, veh=veh, dt=dt, horizon=2.0, x0=x0,
                                            record=True)
        x = np.vstack([x0[None, :], states[:, :, 0]]).T  # (8, n+1)
        x_b, xd_b, th, thd, x_f, xd_f, x_r, xd_r = x
        kinetic = 0.5 * (veh.m_b * xd_b**2 + veh.J * thd**2 + veh.m_f * xd_f**2 + veh.m_r * xd_r**2)
        springs = (potential(st.front_spring + x_f - (x_b - veh.l_f * np.sin(th)), veh.k_f2, veh.n_f2)
                   + potential(st.rear_spring + x_r - (x_b + veh.l_r * np.sin(th)), veh.k_r2, veh.n_r2)
                   + potential(st.front_tyre - x_f, veh.k_f1, veh.n_f1)
                   + potential(st.rear_tyre - x_r, veh.k_r1, veh.n_r1))
        gravity = veh.g * (veh.m_b * x_b + veh.m_f * x_f + veh.m_r * x_r)
        energy = kinetic + springs + gravity
        return np.ptp(energy), np.ptp(kinetic)

    drift, motion = energy_drift(1e-3)
    drift_half, _ = energy_drift(5e-4)
    assert motion > 1.0
    assert drift <= 1e-4 * motion, (drift, motion)
    assert drift_half <= drift / 16.0, (drift, drift_half)


def test_peer_linear_frequency_response():
    """With n = 1, rho = 1 and a small sinusoidal road the model is LTI: compare the
    steady-state rms of the RK4 run against the analytic frequency response."""
    veh = halfcar.Vehicle(n_f1=1.0, n_r1=1.0, n_f2=1.0, n_r2=1.0, rho=1.0)
    A, lam, v, C = 0.001, 2.0, 10.0, 1500.0
    road = halfcar.Road(height=0.0, unevenness_amplitude=A, unevenness_wavelength=lam)
    dt, horizon, tail = 1e-3, 12.0, 4.0  # tail = 20 whole road periods of 0.2 s
    _, signals, _ = halfcar.simulate_rk4(road, v, C, C, veh=veh, dt=dt, horizon=horizon, record=True)
    tail_rms = np.sqrt(np.mean(signals[-int(round(tail / dt)):, :, 0] ** 2, axis=0))

    # M q'' + Cq q' + K q = tyre forcing, q = [x_b, theta, x_f, x_r]
    M = np.diag([veh.m_b, veh.J, veh.m_f, veh.m_r])
    e_f2 = np.array([-1.0, veh.l_f, 1.0, 0.0])  # front suspension compression (theta small)
    e_r2 = np.array([-1.0, -veh.l_r, 0.0, 1.0])
    e_f, e_r = np.eye(4)[2], np.eye(4)[3]
    K = veh.k_f2 * np.outer(e_f2, e_f2) + veh.k_r2 * np.outer(e_r2, e_r2) \
        + veh.k_f1 * np.outer(e_f, e_f) + veh.k_r1 * np.outer(e_r, e_r)
    Cq = C * (np.outer(e_f2, e_f2) + np.outer(e_r2, e_r2)) \
        + veh.c_f1 * np.outer(e_f, e_f) + veh.c_r1 * np.outer(e_r, e_r)
    w = 2.0 * math.pi * v / lam
    Y_f, Y_r = A, A * np.exp(-1j * w * veh.L / v)
    force = e_f * (veh.k_f1 + 1j * w * veh.c_f1) * Y_f + e_r * (veh.k_r1 + 1j * w * veh.c_r1) * Y_r
    Q = np.linalg.solve(-w**2 * M + 1j * w * Cq + K, force)
    amplitudes = np.abs([
        Q[0],
        -e_f2 @ Q,
        -e_r2 @ Q,
        (veh.k_f1 + 1j * w * veh.c_f1) * (Y_f - Q[2]),
        (veh.k_r1 + 1j * w * veh.c_r1) * (Y_r - Q[3]),
        -w**2 * Q[0],
    ])
    expected = amplitudes / math.sqrt(2.0)
    err = np.abs(tail_rms - expected) / expected
    assert np.all(err <= 1e-2), (tail_rms, expected)


def test_peer_population_masks_each_window():
    """One vectorised call over members with different windows equals separate calls."""
    road = halfcar.Road(shape="half_sine", count=3)
    speeds, C_f, C_r = np.array([3.0, 16.0, 11.1]), np.array([500.0, 1500.0, 800.0]), np.array([500.0, 900.0, 2000.0])
    together = halfcar.simulate_rk4(road, speeds, C_f, C_r)
    assert len(set(together.samples.tolist())) == 3
    for i in range(3):
        alone = halfcar.simulate_rk4(road, speeds[i], C_f[i], C_r[i])
        np.testing.assert_allclose(together.rms[:, i], alone.rms[:, 0], rtol=1e-12)
        assert together.wheel_lift[i] == alone.wheel_lift[0]

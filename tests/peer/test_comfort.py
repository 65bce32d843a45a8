"""Self-checks of the peer's comfort and safety figures (bench/peer/halfcar.py, docs/model.md
"Comfort and safety"): the ISO 2631-1 weightings, MTVV, VDV, rms, crest factor, the seat
acceleration, the safety margins and the comfort objective J. No Rust needed; a few seconds.

    .venv/bin/python -m pytest -q -p no:cacheprovider tests/peer/test_comfort.py
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import sosfreqz

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "bench" / "peer"))

import halfcar  # noqa: E402

DT = 1e-3


# ---------------------------------------------------------------------------------------
# weightings
# ---------------------------------------------------------------------------------------


def test_analog_wk_check_values():
    """docs/model.md's check values of the analog |Wk| (ISO 2631-1's table): 0.482 at 1 Hz, 0.967
    at 4 Hz, 1.054 at 6.31 Hz, 0.768 at 16 Hz. The printed digits are the value's leading
    digits (at 16 Hz the formulas give 0.76870, which the table truncates rather than rounds),
    so each value must lie in [printed, printed + 0.001)."""
    checks = {1.0: 0.482, 4.0: 0.967, 6.31: 1.054, 16.0: 0.768}
    got = np.abs(halfcar.analog_weighting_response("Wk", list(checks)))
    for (f, printed), value in zip(checks.items(), got):
        assert printed - 1e-12 <= value < printed + 1e-3, (f, value, printed)


def test_weightings_have_their_sections():
    # Wk: h, l, t, s; We: h, l, t (no upward step)
    assert len(halfcar.weighting_sections("Wk")) == 4
    assert len(halfcar.weighting_sections("We")) == 3
    with pytest.raises(ValueError, match="Wk"):
        halfcar.weighting_sections("Wd")


@pytest.mark.parametrize("name", ["Wk", "We"])
def test_discrete_weighting_matches_analog(name):
    """The bilinear-transformed sections at dt = 1 ms against the analog formulas: complex
    response within 0.5 % from 0.5 to 20 Hz."""
    f = np.geomspace(0.5, 20.0, 60)
    _, H_digital = sosfreqz(halfcar.weighting_sos(name, DT), worN=f, fs=1.0 / DT)
    H_analog = halfcar.analog_weighting_response(name, f)
    err = np.abs(H_digital - H_analog) / np.abs(H_analog)
    assert np.all(err <= 5e-3), (f[np.argmax(err)], err.max())
    # and the bilinear transform is the one without prewarping: at 20 Hz the digital gain
    # is that of the analog filter at (2/dt) tan(pi f dt) / (2 pi) (not equal to it at 20 Hz
    # for Wk, whose response falls there)
    f_warped = math.tan(math.pi * 20.0 * DT) / (math.pi * DT)
    _, H20 = sosfreqz(halfcar.weighting_sos(name, DT), worN=[20.0], fs=1.0 / DT)
    assert abs(H20[0] - halfcar.analog_weighting_response(name, [f_warped])[0]) <= 1e-9 * abs(H20[0])


@pytest.mark.parametrize("f_hz", [1.0, 4.0, 12.5])
def test_steady_sine_through_wk(f_hz):
    """A steady sine of amplitude A through Wk has rms |Wk(f)| A / sqrt 2 (after the start-up
    transient of the 0.4 Hz high-pass has died away; rms over whole periods)."""
    A = 1.7
    t = np.arange(1, 20001) * DT
    out = halfcar.apply_weighting("Wk", A * np.sin(2 * math.pi * f_hz * t), DT)
    tail = out[-10000:]  # last 10 s: whole periods of each test frequency
    expected = abs(halfcar.analog_weighting_response("Wk", [f_hz])[0]) * A / math.sqrt(2.0)
    assert np.sqrt(np.mean(tail * tail)) == pytest.approx(expected, rel=5e-3)


# ---------------------------------------------------------------------------------------
# MTVV, VDV, rms, crest factor on known weighted signals
# ---------------------------------------------------------------------------------------


def figures(a_wz, a_wtheta=None, chunk=300, inside=None):
    """Feed weighted signals (K,) to a one-seat, one-member stream in chunks; its result."""
    a_wz = np.asarray(a_wz, dtype=float)
    a_wtheta = np.zeros_like(a_wz) if a_wtheta is None else np.asarray(a_wtheta, dtype=float)
    inside = np.ones(a_wz.shape, dtype=bool) if inside is None else np.asarray(inside, dtype=bool)
    stream = halfcar.ComfortStream([0.0], 1, DT)
    for start in range(0, a_wz.size, chunk):
        sl = slice(start, start + chunk)
        stream.accumulate(a_wz[sl, None, None], a_wtheta[sl, None], inside[sl, None])
    return {key: float(np.asarray(value).ravel()[0]) for key, value in stream.result().items()}


def test_mtvv_window_is_one_second():
    assert halfcar.mtvv_samples(1e-3) == 1000
    assert halfcar.mtvv_samples(3e-3) == 333
    assert halfcar.mtvv_samples(0.4) == 3  # round(2.5) half away from zero


def test_mtvv_of_a_one_second_burst():
    a = 2.5
    burst = np.zeros(5000)
    burst[1234:2234] = a  # exactly n = 1000 samples, straddling chunk boundaries
    assert figures(burst)["mtvv"] == pytest.approx(a, rel=1e-12)
    short = np.zeros(5000)
    short[1500:1750] = a  # a quarter second: the 1 s running rms is a sqrt(1/4)
    assert figures(short)["mtvv"] == pytest.approx(a / 2.0, rel=1e-12)
    # pitch alone and both together: e = a_wz^2 + a_wtheta^2
    b = 1.5
    assert figures(np.zeros(5000), b * (burst > 0))["mtvv"] == pytest.approx(b, rel=1e-12)
    assert figures(burst, b * (burst > 0))["mtvv"] == pytest.approx(math.hypot(a, b), rel=1e-12)


def test_mtvv_of_a_step():
    a = 0.8
    step = np.where(np.arange(4000) >= 2500, a, 0.0)  # on for the last 1.5 s
    assert figures(step)["mtvv"] == pytest.approx(a, rel=1e-12)
    # samples before the window count as 0: a step at the very start of a 0.6 s window
    # never fills a whole second
    assert figures(np.full(600, a))["mtvv"] == pytest.approx(a * math.sqrt(0.6), rel=1e-12)
    # samples outside the member's window count in nothing
    late = np.where(np.arange(3000) >= 2000, 10.0, 0.0)
    res = figures(late, inside=np.arange(3000) < 2000)
    assert res["mtvv"] == 0.0 and res["vdv"] == 0.0 and res["rms"] == 0.0


def test_vdv_fourth_power_additivity():
    rng = np.random.default_rng(7)
    first, second = rng.normal(0.0, 1.0, 1700), rng.normal(0.0, 2.0, 2300)
    pitch1, pitch2 = rng.normal(0.0, 0.5, 1700), rng.normal(0.0, 0.3, 2300)
    v1 = figures(first, pitch1)["vdv"]
    v2 = figures(second, pitch2)["vdv"]
    v12 = figures(np.concatenate([first, second]), np.concatenate([pitch1, pitch2]))["vdv"]
    assert v12 ** 4 == pytest.approx(v1 ** 4 + v2 ** 4, rel=1e-12)
    # constant a_wz = a and a_wtheta = b over T: VDV = ((a^4 + b^4) T)^(1/4)
    a, b, n = 1.2, 0.7, 2500
    assert figures(np.full(n, a), np.full(n, b))["vdv"] == pytest.approx(((a ** 4 + b ** 4) * n * DT) ** 0.25,
                                                                          rel=1e-12)


def test_rms_and_crest_factor_of_a_sine():
    A, f = 3.0, 2.0
    t = np.arange(1, 3001) * DT  # 3 s = 6 whole periods; a sample falls on each peak
    res = figures(A * np.sin(2 * math.pi * f * t))
    assert res["crest"] == pytest.approx(math.sqrt(2.0), rel=1e-9)
    assert res["rms"] == pytest.approx(A / math.sqrt(2.0), rel=1e-9)
    # the crest factor is of the vertical alone; the rms is of e (vertical and pitch)
    res = figures(A * np.sin(2 * math.pi * f * t), np.full(t.size, 1.0))
    assert res["crest"] == pytest.approx(math.sqrt(2.0), rel=1e-9)
    assert res["rms"] == pytest.approx(math.sqrt(A * A / 2.0 + 1.0), rel=1e-9)


# ---------------------------------------------------------------------------------------
# in the simulation
# ---------------------------------------------------------------------------------------


def test_seat_acceleration_is_the_second_derivative_of_the_seat_height():
    """a_z(p) from the equations of motion against a central second difference of
    x_b - p sin(theta) along a recorded run (a smooth road: half-sines and unevenness)."""
    road = halfcar.Road(shape="half_sine", count=2)
    seats = np.array([0.6, -1.1])
    _, signals, states = halfcar.simulate_rk4(road, 6.0, 900.0, 700.0, record=True)
    x = states[:, :, 0].T  # (8, n)
    y = halfcar.road_input(np.arange(1, x.shape[1] + 1) * DT, 6.0, road)
    damp = halfcar.dampers(np.full(x.shape[1], 900.0), np.full(x.shape[1], 700.0))
    dx, _ = halfcar.derivative(x, y, damp)
    np.testing.assert_allclose(dx[halfcar.XB_D], signals[:, 5, 0], rtol=0, atol=1e-12)
    a_z = halfcar.seat_vertical_acceleration(dx[None, halfcar.XB_D], x[None, halfcar.TH], x[None, halfcar.TH_D],
                                             dx[None, halfcar.TH_D], seats)[0]  # (S, n)
    height = x[halfcar.XB][None, :] - seats[:, None] * np.sin(x[halfcar.TH])[None, :]
    second_difference = (height[:, 2:] - 2.0 * height[:, 1:-1] + height[:, :-2]) / DT ** 2
    err = np.abs(second_difference - a_z[:, 1:-1])
    scale = np.sqrt(np.mean(a_z ** 2, axis=1))
    # the difference is O(dt^2) (a few 1e-3 of the signal where the road's slope jumps);
    # a wrong sign or lever of the pitch term would be of the order of the signal itself
    assert np.all(err.max(axis=1) <= 1e-2 * scale), (err.max(axis=1), scale)
    wrong_sign = x[halfcar.XB][None, :] + seats[:, None] * np.sin(x[halfcar.TH])[None, :]
    wrong_err = np.abs((wrong_sign[:, 2:] - 2.0 * wrong_sign[:, 1:-1] + wrong_sign[:, :-2]) / DT ** 2 - a_z[:, 1:-1])
    assert np.all(wrong_err.max(axis=1) > 0.2 * scale)


@pytest.fixture(scope="module")
def recorded_population():
    """A counted field, two members with different windows (one lifts a wheel), small
    chunks so that the streaming crosses several chunk boundaries."""
    road = halfcar.Road(shape="rectangular", count=2)
    speeds, C_f, C_r = np.array([16.0, 5.0]), np.array([500.0, 1500.0]), np.array([500.0, 900.0])
    seats = (0.10, -0.80, 0.45)
    res, signals, states = halfcar.simulate_rk4(road, speeds, C_f, C_r, record=True, chunk=700, seats_m=seats)
    return road, speeds, C_f, C_r, seats, res, signals, states


def test_streamed_figures_equal_a_one_pass_computation(recorded_population):
    """simulate_rk4's streamed comfort and safety figures against the same quantities
    computed in one pass from the recorded run, each member over its own window."""
    road, speeds, C_f, C_r, seats, res, signals, states = recorded_population
    assert len(set(res.samples.tolist())) == 2
    veh = halfcar.DEFAULT_VEHICLE
    static = np.array([veh.static_tyre_load_front, veh.static_tyre_load_rear])
    n_win = halfcar.mtvv_samples(DT)
    for i in range(speeds.size):
        n = int(res.samples[i])
        x = states[:n, :, i].T
        y = halfcar.road_input(np.arange(1, n + 1) * DT, speeds[i], road)
        dx, aux = halfcar.derivative(x, y, halfcar.dampers(np.full(n, C_f[i]), np.full(n, C_r[i])))
        a_z = halfcar.seat_vertical_acceleration(dx[None, halfcar.XB_D], x[None, halfcar.TH], x[None, halfcar.TH_D],
                                                 dx[None, halfcar.TH_D], seats)[0]
        a_wz = halfcar.apply_weighting("Wk", a_z, DT, axis=1)
        a_wth = 0.4 * halfcar.apply_weighting("We", dx[halfcar.TH_D], DT)  # k_theta = 0.4 m/rad
        e = a_wz ** 2 + a_wth[None, :] ** 2
        running = np.array([np.convolve(row, np.ones(n_win))[:n] for row in e]) / n_win
        expected = {
            "mtvv": np.sqrt(running.max(axis=1)),
            "vdv": (np.sum(a_wz ** 4 + a_wth[None, :] ** 4, axis=1) * DT) ** 0.25,
            "rms": np.sqrt(e.mean(axis=1)),
            "crest": np.abs(a_wz).max(axis=1) / np.sqrt(np.mean(a_wz ** 2, axis=1)),
        }
        for key, value in expected.items():
            np.testing.assert_allclose(res.comfort[key][:, i], value, rtol=1e-9, err_msg=key)
        np.testing.assert_allclose(res.min_tyre_ratio[:, i], (aux.tyre / static[:, None]).min(axis=1), rtol=1e-12)
        np.testing.assert_allclose(res.max_deflection[:, i], np.abs(aux.deflection).max(axis=1), rtol=1e-12)
        np.testing.assert_allclose(res.max_deflection[:, i], np.abs(signals[:n, 1:3, i]).max(axis=0), rtol=1e-12)
    np.testing.assert_array_equal(res.comfort["seats_m"], seats)


def test_a_lifted_wheel_has_tyre_load_ratio_zero(recorded_population):
    *_, res, _, _ = recorded_population
    assert res.wheel_lift.tolist() == [True, False]
    assert res.min_tyre_ratio[:, 0].min() == 0.0
    assert np.all(res.min_tyre_ratio[:, 1] > 0.0)


def test_chunking_changes_nothing():
    road = halfcar.Road(shape="trapezoid", count=1)
    a = halfcar.simulate_rk4(road, [8.0, 12.0], [700.0, 1900.0], [600.0, 300.0], settle=0.5)
    b = halfcar.simulate_rk4(road, [8.0, 12.0], [700.0, 1900.0], [600.0, 300.0], settle=0.5, chunk=333)
    for key in ("mtvv", "vdv", "rms", "crest"):
        np.testing.assert_allclose(a.comfort[key], b.comfort[key], rtol=1e-12, err_msg=key)
    np.testing.assert_allclose(a.min_tyre_ratio, b.min_tyre_ratio, rtol=1e-12)
    np.testing.assert_allclose(a.max_deflection, b.max_deflection, rtol=1e-12)


def test_rk4_comfort_matches_solve_ivp():
    road = halfcar.Road(shape="half_sine", count=1)
    rk4 = halfcar.simulate_rk4(road, 9.0, 1200.0, 800.0, settle=0.5)
    ivp = halfcar.simulate_solve_ivp(road, 9.0, 1200.0, 800.0, settle=0.5)
    for key in ("mtvv", "vdv", "rms", "crest"):
        np.testing.assert_allclose(rk4.comfort[key], ivp.comfort[key], rtol=5e-3, err_msg=key)
    np.testing.assert_allclose(rk4.min_tyre_ratio, ivp.min_tyre_ratio, rtol=5e-3)
    np.testing.assert_allclose(rk4.max_deflection, ivp.max_deflection, rtol=5e-3)


def test_flat_road_has_no_discomfort():
    road = halfcar.Road(height=0.0, unevenness_amplitude=0.0)
    res = halfcar.simulate_rk4(road, 10.0, 500.0, 500.0, horizon=1.5)
    assert np.all(res.comfort["mtvv"] < 1e-9) and np.all(res.comfort["vdv"] < 1e-9)
    np.testing.assert_allclose(res.min_tyre_ratio, 1.0, rtol=1e-9)
    assert np.all(res.max_deflection < 1e-9)


# ---------------------------------------------------------------------------------------
# violation and the comfort objective J
# ---------------------------------------------------------------------------------------


def test_defaults_are_model_md():
    assert halfcar.DEFAULT_SEATS_M == (0.10, -0.80)
    limits = halfcar.Limits()
    assert (limits.mtvv_mps2, limits.min_tyre_load_ratio, limits.max_deflection_m) == (3.0, 0.1, 0.08)
    assert halfcar.DEFAULT_SPEED_MIN_MPS == pytest.approx(1.3889, abs=1e-4)  # 5 km/h
    assert halfcar.DEFAULT_SPEED_MAX_MPS == pytest.approx(16.667, abs=1e-3)  # 60 km/h
    with pytest.raises(ValueError, match="mtvv_mps2"):
        halfcar.Limits(mtvv_mps2=0.0)


def test_violation_sums_each_term_over_both_axles():
    limits = halfcar.Limits(mtvv_mps2=3.0, min_tyre_load_ratio=0.1, max_deflection_m=0.08)
    V = halfcar.violation([4.5, 3.0], [[0.0, 0.1], [0.05, 0.5]], [[0.1, 0.08], [0.02, 0.01]], limits)
    # 4.5/3 - 1 = 0.5; 1 - 0/0.1 = 1 and 1 - 0.05/0.1 = 0.5; 0.1/0.08 - 1 = 0.25
    np.testing.assert_allclose(V, [0.5 + 1.0 + 0.5 + 0.25, 0.0], rtol=1e-12)
    assert V[1] == 0.0  # every constraint met exactly: feasible


def test_objective_order():
    rng = np.random.default_rng(3)
    limits = halfcar.Limits()
    v_lo, v_hi = halfcar.DEFAULT_SPEED_MIN_MPS, halfcar.DEFAULT_SPEED_MAX_MPS
    n = 400
    speed = rng.uniform(v_lo, v_hi, n)
    mtvv = rng.uniform(0.0, 6.0, n)
    ratio = rng.uniform(0.0, 1.0, (2, n))
    defl = rng.uniform(0.0, 0.12, (2, n))
    V = halfcar.violation(mtvv, ratio, defl, limits)
    J, feasible = halfcar.comfort_objective(speed, mtvv, V, v_lo, v_hi, limits)
    assert 20 < feasible.sum() < n - 20
    assert J[feasible].max() < J[~feasible].min()  # every feasible point beats every infeasible one
    # of two feasible points the faster wins whatever their comfort, once v_hi/v differs by
    # more than eps (the most that eps MTVV/M can add to a feasible point)
    fs = np.flatnonzero(feasible)
    time_term = v_hi / speed[fs]
    clearly_faster = time_term[:, None] < time_term[None, :] - 0.01  # [a, b]: a clearly faster than b
    assert clearly_faster.sum() > 1000
    assert np.all((J[fs][:, None] < J[fs][None, :])[clearly_faster])
    # equally fast: the more comfortable wins; feasible J = v_hi/v + eps MTVV/M
    J2, _ = halfcar.comfort_objective([5.0, 5.0], [1.0, 2.0], [0.0, 0.0], v_lo, v_hi, limits)
    assert J2[0] < J2[1]
    np.testing.assert_allclose(J2, v_hi / 5.0 + 0.01 * np.array([1.0, 2.0]) / 3.0, rtol=1e-15)
    # infeasible: J = v_hi/v_lo + 1 + eps + V, the more violating loses
    J3, f3 = halfcar.comfort_objective([5.0, 5.0], [1.0, 1.0], [0.2, 0.7], v_lo, v_hi, limits)
    assert not f3.any()
    np.testing.assert_allclose(J3, v_hi / v_lo + 1.01 + np.array([0.2, 0.7]), rtol=1e-15)


def test_paper_mode_objective_is_eq19():
    road = halfcar.Road(shape="trapezoid", count=1)
    paper = halfcar.evaluate(road, 8.0, 900.0, 700.0, objective_mode="paper", settle=0.2)
    comfort = halfcar.evaluate(road, 8.0, 900.0, 700.0, objective_mode="comfort", settle=0.2)
    assert paper["objective"] == paper["paper_objective"] == comfort["paper_objective"]
    assert comfort["objective"] != comfort["paper_objective"]
    pop = halfcar.evaluate_population(road, 8.0, 900.0, 700.0, settle=0.2)
    assert paper["objective"] == float(pop["objective"][0])
    assert comfort["objective"] == float(pop["J"][0])
    assert paper["affinity"] == pytest.approx(1.0 / paper["objective"], rel=1e-15)
    assert comfort["affinity"] == pytest.approx(1.0 / comfort["objective"], rel=1e-15)


# ---------------------------------------------------------------------------------------
# the peer's command line
# ---------------------------------------------------------------------------------------


def run_peer(*args):
    return subprocess.run([sys.executable, str(REPO / "bench" / "peer" / "halfcar.py"), "evaluate", *args],
                          capture_output=True, text=True, timeout=60)


def test_cli_reports_comfort_and_safety():
    proc = run_peer("--shape", "half_sine", "--count", "1", "--speed", "10", "--damping-front", "800",
                    "--damping-rear", "600", "--seat-positions", "0.2,-0.5,-1.0", "--mtvv-limit", "0.5",
                    "--speed-min", "2", "--speed-max", "12", "--settle", "0.2", "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert {"objective_mode", "objective", "paper_objective", "comfort", "safety", "violation",
            "feasible"} <= set(doc)
    assert [s["position_m"] for s in doc["comfort"]["seats"]] == [0.2, -0.5, -1.0]
    assert set(doc["comfort"]["seats"][0]) == {"position_m", "mtvv_mps2", "vdv_mps1_75", "rms_mps2", "crest_factor"}
    assert set(doc["safety"]) == {"min_tyre_load_ratio_front", "min_tyre_load_ratio_rear", "max_deflection_front_m",
                                  "max_deflection_rear_m"}
    worst = max(s["mtvv_mps2"] for s in doc["comfort"]["seats"])
    assert doc["comfort"]["worst_mtvv_mps2"] == worst
    assert worst > 0.5 and not doc["feasible"]  # the tight limit is violated
    assert doc["objective"] == pytest.approx(12.0 / 2.0 + 1.01 + doc["violation"], rel=1e-12)


@pytest.mark.parametrize("args,name", [
    (["--seat-positions", "0.1,abc"], "seat-positions"),
    (["--mtvv-limit", "0"], "mtvv-limit"),
    (["--objective", "fastest"], "objective"),
    (["--speed-min", "9", "--speed-max", "3"], "speed-min"),
], ids=["bad-seat", "zero-limit", "unknown-objective", "inverted-bounds"])
def test_cli_rejects_bad_comfort_arguments(args, name):
    proc = run_peer("--speed", "5", "--damping-front", "500", "--damping-rear", "500", *args)
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and name in lines[0], proc.stderr

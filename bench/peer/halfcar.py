#!/usr/bin/env python3
"""Independent peer implementation of the speed-advisor half-car model (MODEL.md).

This is a straight NumPy/SciPy transcription of /work/shared/MODEL.md, written without
looking at the Rust code so that the two can be cross-checked:

* 4-DOF nonlinear half-car (body heave, pitch, front and rear wheel hop) with the
  power-law spring F(d) = sgn(d) 100^(n-1) k |d|^n, asymmetric dampers and tyres that
  can lift off;
* road = bump field (trapezoid / half_sine / rectangular) + sinusoidal unevenness;
* classical fixed-step RK4, vectorised over a population of operating points
  (speed, C_f2, C_r2): one call integrates many antibodies at once;
* rms metrics over the evaluation window, the Eq. 19 objective and the affinity 1/F;
* a SciPy ``solve_ivp`` (RK45) path for a single operating point as a cross-check.

Command line:

    python bench/peer/halfcar.py evaluate --shape trapezoid --speed 8 \
        --damping-front 900 --damping-rear 700 --json
    python bench/peer/halfcar.py bench --population 30 --horizon 120 --repeats 3 --json
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

# ---------------------------------------------------------------------------------------
# Vehicle (MODEL.md table = paper Table 2)
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Vehicle:
    l_f: float = 1.123  # CG to front axle [m]
    l_r: float = 1.377  # CG to rear axle [m]
    m_b: float = 1180.0  # sprung mass [kg]
    J: float = 633.615  # pitch inertia [kg m^2]
    m_f: float = 50.0  # front unsprung mass [kg]
    m_r: float = 45.0  # rear unsprung mass [kg]
    k_f1: float = 140_000.0  # tyre springs [N/m]
    k_r1: float = 140_000.0
    n_f1: float = 1.25
    n_r1: float = 1.25
    k_f2: float = 36_952.0  # suspension springs [N/m]
    k_r2: float = 30_130.0
    n_f2: float = 1.5
    n_r2: float = 1.5
    c_f1: float = 10.0  # tyre damping [N s/m]
    c_r1: float = 10.0
    rho: float = 359.7 / 500.0  # compression coefficient = rho * C (extension C)
    g: float = 9.81

    @property
    def L(self) -> float:
        return self.l_f + self.l_r

    @property
    def m_bf(self) -> float:
        """Sprung mass carried by the front axle."""
        return self.m_b * self.l_r / self.L

    @property
    def m_br(self) -> float:
        """Sprung mass carried by the rear axle."""
        return self.m_b * self.l_f / self.L

    @property
    def static_tyre_load_front(self) -> float:
        return (self.m_bf + self.m_f) * self.g

    @property
    def static_tyre_load_rear(self) -> float:
        return (self.m_br + self.m_r) * self.g


DEFAULT_VEHICLE = Vehicle()


def spring_force(delta, k, n):
    """Eq. 3: F(d) = sgn(d) * 100^(n-1) * k * |d|^n  (d in metres, compression positive)."""
    return power_law(delta, spring_coefficient(k, n), n)


def spring_coefficient(k, n):
    """a = 100^(n-1) k of Eq. 3 (k is quoted per centimetre^(n-1))."""
    return 100.0 ** (np.asarray(n, dtype=float) - 1.0) * k


def power_law(delta, a, n):
    """sgn(d) * a * |d|^n, the spring law with its coefficient precomputed."""
    return np.copysign(a * np.abs(delta) ** n, delta)


def static_compression(load: float, k: float, n: float) -> float:
    """Solve F(Delta) = load for Delta > 0 with the same spring law."""
    return (load / (100.0 ** (n - 1.0) * k)) ** (1.0 / n)


@dataclass(frozen=True)
class StaticCompressions:
    front_spring: float  # Delta_f2
    rear_spring: float  # Delta_r2
    front_tyre: float  # Delta_f1
    rear_tyre: float  # Delta_r1


def static_compressions(veh: Vehicle = DEFAULT_VEHICLE) -> StaticCompressions:
    g = veh.g
    return StaticCompressions(
        front_spring=static_compression(veh.m_bf * g, veh.k_f2, veh.n_f2),
        rear_spring=static_compression(veh.m_br * g, veh.k_r2, veh.n_r2),
        front_tyre=static_compression((veh.m_bf + veh.m_f) * g, veh.k_f1, veh.n_f1),
        rear_tyre=static_compression((veh.m_br + veh.m_r) * g, veh.k_r1, veh.n_r1),
    )


# ---------------------------------------------------------------------------------------
# Road
# ---------------------------------------------------------------------------------------

SHAPES = ("trapezoid", "half_sine", "rectangular")


@dataclass(frozen=True)
class Road:
    shape: str = "trapezoid"
    height: float = 0.015  # h [m]
    width: float = 0.5  # w [m]
    spacing: float = 0.5  # d [m]
    ramp: float | None = None  # r [m], trapezoid only; default w/3
    count: int = 0  # N bumps; 0 = unbounded field
    unevenness_amplitude: float = 0.001  # A [m]
    unevenness_wavelength: float = 2.0  # lambda [m]

    def __post_init__(self):
        def finite(name, value):
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number, got {value!r}")

        if self.shape not in SHAPES:
            raise ValueError(f"shape must be one of {', '.join(SHAPES)}, got {self.shape!r}")
        for name in ("height", "width", "spacing", "unevenness_amplitude", "unevenness_wavelength"):
            finite(name, getattr(self, name))
        if self.height < 0:
            raise ValueError(f"height must be >= 0, got {self.height}")
        if self.width <= 0:
            raise ValueError(f"width must be > 0, got {self.width}")
        if self.spacing < 0:
            raise ValueError(f"spacing must be >= 0, got {self.spacing}")
        if self.unevenness_amplitude < 0:
            raise ValueError(f"unevenness_amplitude must be >= 0, got {self.unevenness_amplitude}")
        if self.unevenness_wavelength <= 0:
            raise ValueError(f"unevenness_wavelength must be > 0, got {self.unevenness_wavelength}")
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 0:
            raise ValueError(f"count must be an integer >= 0, got {self.count!r}")
        if self.ramp is not None:
            finite("ramp", self.ramp)
            if not (0 < self.ramp <= self.width / 2):
                raise ValueError(f"ramp must be in (0, width/2], got {self.ramp}")

    @property
    def period(self) -> float:
        """P = w + d."""
        return self.width + self.spacing

    @property
    def ramp_length(self) -> float:
        """Trapezoid ramp r (default w/3)."""
        return self.width / 3.0 if self.ramp is None else self.ramp

    def to_json(self) -> dict:
        return {
            "shape": self.shape,
            "height_m": self.height,
            "width_m": self.width,
            "spacing_m": self.spacing,
            "ramp_m": self.ramp_length,
            "count": self.count,
            "unevenness_amplitude_m": self.unevenness_amplitude,
            "unevenness_wavelength_m": self.unevenness_wavelength,
        }


def bump_phase(s, road: Road):
    """Phase p = s mod P and the bump index floor(s/P) (index derived from the same
    remainder so that the two never disagree at a period boundary)."""
    P = road.period
    s = np.asarray(s, dtype=float)
    p = np.fmod(s, P)  # exact for s >= 0, the only place where bumps exist
    index = np.rint((s - p) / P)
    return p, index


def bump_profile(s, road: Road):
    """Bump height and slope dy/ds at road position s (arrays).

    Bumps occupy s >= 0; inside a bump means p < w (intervals are closed on the left and
    open on the right: [0, r), [r, w - r), [w - r, w)).
    """
    s = np.asarray(s, dtype=float)
    h, w = road.height, road.width
    p, index = bump_phase(s, road)
    inside = (s >= 0.0) & (p < w)
    if road.count > 0:
        inside &= index < road.count
    if road.shape == "trapezoid":
        r = road.ramp_length
        up = p < r
        down = p >= w - r
        height = np.where(up, h * p / r, np.where(down, h * (w - p) / r, h))
        slope = np.where(up, h / r, np.where(down, -h / r, 0.0))
    elif road.shape == "half_sine":
        arg = math.pi * p / w
        height = h * np.sin(arg)
        slope = h * math.pi / w * np.cos(arg)
    elif road.shape == "rectangular":
        height = np.full_like(p, h)
        slope = np.zeros_like(p)  # the step's impulse is neglected
    else:  # pragma: no cover - Road validates the shape
        raise ValueError(road.shape)
    return np.where(inside, height, 0.0), np.where(inside, slope, 0.0)


def unevenness_profile(s, road: Road):
    """A sin(2 pi s / lambda), everywhere (also s < 0), and its slope."""
    k = 2.0 * math.pi / road.unevenness_wavelength
    A = road.unevenness_amplitude
    ks = k * np.asarray(s, dtype=float)
    return A * np.sin(ks), A * k * np.cos(ks)


def road_profile(s, road: Road):
    """Road height y(s) and slope dy/ds."""
    yb, db = bump_profile(s, road)
    yu, du = unevenness_profile(s, road)
    return yb + yu, db + du


def road_input(t, v, road: Road, veh: Vehicle = DEFAULT_VEHICLE):
    """Road under both wheels at time t for speed v (broadcasting arrays).

    Front wheel at s_f = v t, rear at s_r = v t - L; ydot = v dy/ds.
    Returns (y, ydot), each stacked as [front, rear] along a new leading axis.
    """
    s_f = v * t
    s = np.stack(np.broadcast_arrays(s_f, s_f - veh.L))
    y, slope = road_profile(s, road)
    return y, v * slope


def road_breakpoints(road: Road, v: float, T: float, veh: Vehicle = DEFAULT_VEHICLE):
    """Times in (0, T) where the road input of either wheel is non-smooth (bump edges and
    ramp ends). Used only by the solve_ivp path, which integrates piecewise between them."""
    if road.height == 0.0:
        return np.empty(0)
    P, w = road.period, road.width
    n_seen = int(math.floor((v * T) / P)) + 1
    n = n_seen if road.count == 0 else min(road.count, n_seen)
    if road.shape == "trapezoid":
        offsets = np.array([0.0, road.ramp_length, w - road.ramp_length, w])
    else:
        offsets = np.array([0.0, w])
    edges = (np.arange(n)[:, None] * P + offsets[None, :]).ravel()
    times = np.concatenate([edges / v, (edges + veh.L) / v])
    times = np.unique(times[(times > 0.0) & (times < T)])
    return times


# ---------------------------------------------------------------------------------------
# Equations of motion
# ---------------------------------------------------------------------------------------

# State x = [x_b, xd_b, theta, thetad, x_f, xd_f, x_r, xd_r] (rows of an (8, P) array).
XB, XB_D, TH, TH_D, XF, XF_D, XR, XR_D = range(8)
WHEEL = slice(XF, None, 2)  # rows of x_f, x_r
WHEEL_D = slice(XF_D, None, 2)  # rows of xd_f, xd_r


@dataclass(frozen=True)
class Axles:
    """Per-axle constants stacked as (2, 1) columns [front, rear], so that the suspension
    and tyre laws are evaluated for both axles with one array operation."""

    lever: np.ndarray  # z_b = x_b + lever * sin(theta): [-l_f, +l_r]
    spring_a: np.ndarray  # 100^(n_2 - 1) k_2
    spring_n: np.ndarray  # n_2
    spring_static: np.ndarray  # Delta_2
    tyre_a: np.ndarray  # 100^(n_1 - 1) k_1
    tyre_n: np.ndarray  # n_1
    tyre_static: np.ndarray  # Delta_1
    tyre_c: np.ndarray  # c_1
    wheel_mass: np.ndarray  # m_f, m_r
    static_tyre_load: np.ndarray  # (m_bf + m_f) g, (m_br + m_r) g


def axles(veh: Vehicle = DEFAULT_VEHICLE) -> Axles:
    st = static_compressions(veh)

    def col(front, rear):
        return np.array([[front], [rear]], dtype=float)

    return Axles(
        lever=col(-veh.l_f, veh.l_r),
        spring_a=spring_coefficient(col(veh.k_f2, veh.k_r2), col(veh.n_f2, veh.n_r2)),
        spring_n=col(veh.n_f2, veh.n_r2),
        spring_static=col(st.front_spring, st.rear_spring),
        tyre_a=spring_coefficient(col(veh.k_f1, veh.k_r1), col(veh.n_f1, veh.n_r1)),
        tyre_n=col(veh.n_f1, veh.n_r1),
        tyre_static=col(st.front_tyre, st.rear_tyre),
        tyre_c=col(veh.c_f1, veh.c_r1),
        wheel_mass=col(veh.m_f, veh.m_r),
        static_tyre_load=col(veh.static_tyre_load_front, veh.static_tyre_load_rear),
    )


@dataclass(frozen=True)
class Dampers:
    """Damper coefficients of a population, (2, P) = [front, rear]."""

    extension: np.ndarray  # C (rebound), delta_dot <= 0
    compression: np.ndarray  # rho * C, delta_dot > 0


def dampers(C_f, C_r, veh: Vehicle = DEFAULT_VEHICLE) -> Dampers:
    C = np.stack(np.broadcast_arrays(np.atleast_1d(np.asarray(C_f, float)), np.atleast_1d(np.asarray(C_r, float))))
    return Dampers(extension=C, compression=veh.rho * C)


def damper_force(rate, dampers: Dampers):
    """c * rate with c = rho*C when compressing (rate > 0) and C in extension."""
    return np.where(rate > 0.0, dampers.compression, dampers.extension) * rate


def suspension_force(compression, rate, ax: Axles, dampers: Dampers):
    """Force on the body (up positive): F(Delta_2 + delta_2) + c delta_2_dot."""
    return power_law(ax.spring_static + compression, ax.spring_a, ax.spring_n) + damper_force(rate, dampers)


def tyre_force(compression, rate, ax: Axles):
    """max(0, F(Delta_1 + delta_1) + c_1 delta_1_dot) while Delta_1 + delta_1 > 0, else 0."""
    total = ax.tyre_static + compression
    force = np.maximum(power_law(total, ax.tyre_a, ax.tyre_n) + ax.tyre_c * rate, 0.0)
    return np.where(total > 0.0, force, 0.0)


@dataclass
class Aux:
    """Quantities computed inside the derivative that the metrics need, (2, P) each."""

    deflection: np.ndarray  # [x_b - l_f sin(theta) - x_f, x_b + l_r sin(theta) - x_r]
    tyre: np.ndarray  # [F_f1, F_r1]


def derivative(x, road_in, damp: Dampers, veh: Vehicle = DEFAULT_VEHICLE, ax: Axles | None = None):
    """dx/dt for a population of states x of shape (8, P); road_in = (y, ydot) of (2, P)."""
    if ax is None:
        ax = axles(veh)
    y, yd = road_in
    sin_th, cos_th = np.sin(x[TH]), np.cos(x[TH])

    # body attachment points z_bf = x_b - l_f sin(theta), z_br = x_b + l_r sin(theta)
    # and their velocities (chain rule)
    z_b = x[XB] + ax.lever * sin_th
    zd_b = x[XB_D] + ax.lever * (cos_th * x[TH_D])

    # suspension: compression delta_2 = x_wheel - z_b; F_2 acts on the body, up positive
    x_w, xd_w = x[WHEEL], x[WHEEL_D]
    delta_2 = x_w - z_b
    F_2 = suspension_force(delta_2, xd_w - zd_b, ax, damp)

    # tyres: compression delta_1 = y - x_wheel
    F_1 = tyre_force(y - x_w, yd - xd_w, ax)

    dx = np.empty(np.shape(x), dtype=float)
    dx[0::2] = x[1::2]  # d/dt of every displacement is its velocity
    dx[XB_D] = (F_2[0] + F_2[1]) / veh.m_b - veh.g
    dx[TH_D] = cos_th * (veh.l_r * F_2[1] - veh.l_f * F_2[0]) / veh.J
    dx[WHEEL_D] = (F_1 - F_2) / ax.wheel_mass - veh.g
    return dx, Aux(deflection=-delta_2, tyre=F_1)


# ---------------------------------------------------------------------------------------
# Evaluation window and metrics
# ---------------------------------------------------------------------------------------

METRICS = (
    "body_displacement_m",
    "deflection_front_m",
    "deflection_rear_m",
    "tyre_load_front_n",
    "tyre_load_rear_n",
    "body_acceleration_mps2",
)
OBJECTIVE_WEIGHTS = np.array([0.20, 0.15, 0.15, 0.25, 0.25])  # metrics 1-5
REFERENCE_SPEED = 40.0 / 3.6  # m/s
REFERENCE_DAMPING = 500.0  # N s/m, front and rear
DEFAULT_DT = 1e-3
DEFAULT_HORIZON = 120.0
DEFAULT_SETTLE = 2.0


def evaluation_window(road: Road, v, horizon: float = DEFAULT_HORIZON, settle: float = DEFAULT_SETTLE,
                      veh: Vehicle = DEFAULT_VEHICLE):
    """T = horizon for an unbounded field; ((N-1)P + w + L)/v + settle for N bumps."""
    v = np.asarray(v, dtype=float)
    if road.count == 0:
        return np.full(v.shape, float(horizon))
    return ((road.count - 1) * road.period + road.width + veh.L) / v + settle


def number_of_samples(T, dt: float):
    """Samples at t = dt, 2dt, ... up to T: floor(T/dt + 1e-9) of them."""
    return np.floor(np.asarray(T, dtype=float) / dt + 1e-9).astype(np.int64)


def sample_metrics(x, dx, aux: Aux, ax: Axles, out=None):
    """The six metric signals (METRICS order) at sampled states x (8, P), shape (6, P):
    x_b, the two suspension deflections, the two dynamic tyre loads F_1 - static load,
    and the body acceleration xdd_b (dx evaluated with the road at the sample time)."""
    if out is None:
        out = np.empty((6,) + np.shape(x)[1:])
    out[0] = x[XB]
    out[1:3] = aux.deflection
    np.subtract(aux.tyre, ax.static_tyre_load, out=out[3:5])
    out[5] = dx[XB_D]
    return out


@dataclass
class SimulationResult:
    rms: np.ndarray  # (6, P) in METRICS order
    wheel_lift: np.ndarray  # (P,) bool: any sampled tyre force <= 0
    window: np.ndarray  # (P,) T [s]
    samples: np.ndarray  # (P,) number of samples


def _as_population(speed, C_f, C_r):
    speed, C_f, C_r = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, dtype=float)) for a in (speed, C_f, C_r)))
    if speed.ndim != 1:
        raise ValueError("operating points must be scalars or 1-D arrays")
    if not np.all(np.isfinite(speed)) or np.any(speed <= 0):
        raise ValueError("speed must be finite and > 0")
    if not (np.all(np.isfinite(C_f)) and np.all(np.isfinite(C_r))) or np.any(C_f < 0) or np.any(C_r < 0):
        raise ValueError("damping must be finite and >= 0")
    return speed.copy(), C_f.copy(), C_r.copy()


# ---------------------------------------------------------------------------------------
# Fixed-step RK4, vectorised over a population
# ---------------------------------------------------------------------------------------


def simulate_rk4(road: Road, speed, C_f, C_r, *, dt: float = DEFAULT_DT, horizon: float = DEFAULT_HORIZON,
                 settle: float = DEFAULT_SETTLE, veh: Vehicle = DEFAULT_VEHICLE, x0=None,
                 chunk: int = 2000, record: bool = False):
    """Integrate a population of operating points (arrays of shape (P,)) with classical RK4.

    All antibodies are stepped together up to the longest window; samples beyond an
    antibody's own window are masked out of its metrics. With ``record=True`` the sampled
    metric signals (n_max, 6, P) and states (n_max, 8, P) are returned as well (for tests).
    """
    speed, C_f, C_r = _as_population(speed, C_f, C_r)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError("dt must be > 0")
    n_pop = speed.size
    ax = axles(veh)
    damp = dampers(C_f, C_r, veh)
    T = evaluation_window(road, speed, horizon, settle, veh)
    n_samples = number_of_samples(T, dt)
    n_max = int(n_samples.max())

    x = np.zeros((8, n_pop)) if x0 is None else np.array(np.broadcast_to(np.asarray(x0, float).reshape(8, -1), (8, n_pop)))
    half, sixth = 0.5 * dt, dt / 6.0
    k1, _ = derivative(x, road_input(0.0, speed, road, veh), damp, veh, ax)

    sum_sq = np.zeros((6, n_pop))
    min_tyre = np.full(n_pop, np.inf)
    signals = np.empty((chunk, 6, n_pop))  # metric signals of one chunk of samples
    tyres = np.empty((chunk, 2, n_pop))  # tyre forces of one chunk of samples
    if record:
        rec_signals = np.empty((n_max, 6, n_pop))
        rec_states = np.empty((n_max, 8, n_pop))

    for start in range(0, n_max, chunk):
        stop = min(start + chunk, n_max)
        steps = np.arange(start, stop)
        t_begin = steps * dt  # t_k = k dt
        t_mid = t_begin + half
        t_end = (steps + 1) * dt
        # road inputs of the whole chunk at once: (2, 2, K, P) = (y/ydot, front/rear, step, member)
        road_mid = np.array(road_input(t_mid[:, None], speed[None, :], road, veh))
        road_end = np.array(road_input(t_end[:, None], speed[None, :], road, veh))
        for j in range(stop - start):
            rm = road_mid[:, :, j]
            k2, _ = derivative(x + half * k1, rm, damp, veh, ax)
            k3, _ = derivative(x + half * k2, rm, damp, veh, ax)
            re = road_end[:, :, j]
            k4, _ = derivative(x + dt * k3, re, damp, veh, ax)
            x = x + sixth * (k1 + 2.0 * (k2 + k3) + k4)
            # sample at t_{k+1}; the derivative there is also k1 of the next step
            k1, aux = derivative(x, re, damp, veh, ax)
            sample_metrics(x, k1, aux, ax, out=signals[j])
            tyres[j] = aux.tyre
            if record:
                rec_states[start + j] = x
        K = stop - start
        sig = signals[:K]
        inside = (steps[:, None] + 1) <= n_samples[None, :]  # sample index 1..n within own window
        sum_sq += np.einsum("kmp,kp->mp", sig * sig, inside)
        # wheel lift: any sampled tyre force <= 0 inside the window
        tyre_min = tyres[:K].min(axis=1)
        min_tyre = np.minimum(min_tyre, np.where(inside, tyre_min, np.inf).min(axis=0))
        if record:
            rec_signals[start:stop] = sig
    result = SimulationResult(
        rms=np.sqrt(sum_sq / n_samples[None, :]),
        wheel_lift=min_tyre <= 0.0,
        window=T,
        samples=n_samples,
    )
    if record:
        return result, rec_signals, rec_states
    return result


# ---------------------------------------------------------------------------------------
# Cross-check: adaptive RK45 (scipy.integrate.solve_ivp) for one operating point
# ---------------------------------------------------------------------------------------


def simulate_solve_ivp(road: Road, speed: float, C_f: float, C_r: float, *, dt: float = DEFAULT_DT,
                       horizon: float = DEFAULT_HORIZON, settle: float = DEFAULT_SETTLE,
                       veh: Vehicle = DEFAULT_VEHICLE, rtol: float = 1e-8, atol: float = 1e-11):
    """Same metrics as simulate_rk4 for a single operating point, integrated with RK45.

    The road input is non-smooth at bump edges and ramp ends, so the integration is split
    at those instants and each piece sees the road of its own interval (the road is
    evaluated at t clamped 1e-10 s inside the piece). States at the sample times
    t = dt, 2dt, ... come from the dense output; the metrics are then evaluated from those
    states exactly as in the RK4 path (road at the sample time).
    """
    from scipy.integrate import solve_ivp

    speed, C_f, C_r = (float(a[0]) for a in _as_population(speed, C_f, C_r))
    ax = axles(veh)
    damp = dampers(C_f, C_r, veh)
    T = float(evaluation_window(road, speed, horizon, settle, veh))
    n = int(number_of_samples(T, dt))
    t_samples = np.arange(1, n + 1) * dt
    t_final = t_samples[-1]
    edges = np.concatenate([[0.0], road_breakpoints(road, speed, t_final, veh), [t_final]])
    eps = 1e-10

    states = np.empty((8, n))
    x = np.zeros(8)
    next_sample = 0
    for a, b in zip(edges[:-1], edges[1:]):
        lo, hi = a + eps, b - eps
        if hi < lo:
            lo = hi = 0.5 * (a + b)

        def rhs(t, y, lo=lo, hi=hi):
            tt = min(max(t, lo), hi)
            return derivative(y[:, None], road_input(np.array([tt]), speed, road, veh), damp, veh, ax)[0][:, 0]

        sol = solve_ivp(rhs, (a, b), x, method="RK45", rtol=rtol, atol=atol, dense_output=True)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{a}, {b}]: {sol.message}")
        stop = int(np.searchsorted(t_samples, b, side="right"))
        if stop > next_sample:
            states[:, next_sample:stop] = sol.sol(t_samples[next_sample:stop])
            next_sample = stop
        x = sol.y[:, -1]

    # metrics at the samples, exactly as in the RK4 path (road at the sample time);
    # each sample is treated as one member of a population with the same dampers
    damp_n = Dampers(np.repeat(damp.extension, n, axis=1), np.repeat(damp.compression, n, axis=1))
    dx, aux = derivative(states, road_input(t_samples, speed, road, veh), damp_n, veh, ax)
    sig = sample_metrics(states, dx, aux, ax)
    wheel_lift = bool(np.any(aux.tyre <= 0.0))
    return SimulationResult(
        rms=np.sqrt(np.mean(sig * sig, axis=1))[:, None],
        wheel_lift=np.array([wheel_lift]),
        window=np.array([T]),
        samples=np.array([n]),
    )


# ---------------------------------------------------------------------------------------
# Objective (Eq. 19) and affinity
# ---------------------------------------------------------------------------------------


def objective(rms, rms_ref):
    """F = sum_i w_i rms_i / rms_i,ref over metrics 1-5 (rms of shape (6, P) or (6,))."""
    rms = np.asarray(rms, dtype=float)
    ref = np.asarray(rms_ref, dtype=float).reshape((6,) + (1,) * (rms.ndim - 1))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = rms[:5] / ref[:5]
    return np.tensordot(OBJECTIVE_WEIGHTS, ratios, axes=1)


def affinity(F):
    with np.errstate(divide="ignore"):
        return 1.0 / np.asarray(F, dtype=float)


def reference_metrics(road: Road, *, method: str = "rk4", **kwargs):
    """rms metrics of the same road at v_ref = 40 km/h, C_f2 = C_r2 = 500 N s/m."""
    sim = simulate_rk4 if method == "rk4" else simulate_solve_ivp
    return sim(road, REFERENCE_SPEED, REFERENCE_DAMPING, REFERENCE_DAMPING, **kwargs).rms[:, 0]


def evaluate_population(road: Road, speed, C_f, C_r, *, method: str = "rk4", include_reference: bool = True,
                        **kwargs):
    """Metrics, objective and affinity for a population.

    With method 'rk4' the reference operating point is integrated in the same vectorised
    call as the population (as an extra member). Returns a dict of arrays.
    """
    speed, C_f, C_r = _as_population(speed, C_f, C_r)
    if method == "rk4":
        if include_reference:
            res = simulate_rk4(road, np.append(speed, REFERENCE_SPEED), np.append(C_f, REFERENCE_DAMPING),
                               np.append(C_r, REFERENCE_DAMPING), **kwargs)
            ref = res.rms[:, -1]
            rms, lift, window = res.rms[:, :-1], res.wheel_lift[:-1], res.window[:-1]
        else:
            res = simulate_rk4(road, speed, C_f, C_r, **kwargs)
            ref, rms, lift, window = None, res.rms, res.wheel_lift, res.window
    elif method == "solve_ivp":
        parts = [simulate_solve_ivp(road, v, cf, cr, **kwargs) for v, cf, cr in zip(speed, C_f, C_r)]
        rms = np.concatenate([p.rms for p in parts], axis=1)
        lift = np.concatenate([p.wheel_lift for p in parts])
        window = np.concatenate([p.window for p in parts])
        ref = reference_metrics(road, method="solve_ivp", **kwargs) if include_reference else None
    else:
        raise ValueError(f"method must be rk4 or solve_ivp, got {method!r}")
    out = {"speed": speed, "C_f": C_f, "C_r": C_r, "rms": rms, "wheel_lift": lift, "window": window}
    if ref is not None:
        F = objective(rms, ref)
        out.update(reference_rms=ref, objective=F, affinity=affinity(F))
    return out


def evaluate(road: Road, speed: float, C_f: float, C_r: float, *, method: str = "rk4", **kwargs) -> dict:
    """One operating point, as the JSON document of the CLI."""
    out = evaluate_population(road, speed, C_f, C_r, method=method, **kwargs)

    def number(value):
        value = float(value)
        return value if math.isfinite(value) else None  # e.g. a flat road: F = 0/0

    return {
        "road": road.to_json(),
        "speed_mps": float(speed),
        "damping_front_ns_per_m": float(C_f),
        "damping_rear_ns_per_m": float(C_r),
        "window_s": float(out["window"][0]),
        "rms": {name: float(out["rms"][i, 0]) for i, name in enumerate(METRICS)},
        "wheel_lift": bool(out["wheel_lift"][0]),
        "objective": number(out["objective"][0]),
        "affinity": number(out["affinity"][0]),
    }


# ---------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------


class CliError(Exception):
    pass


def _finite(name, positive=False, nonnegative=False):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: not a number: {text!r}")
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{name}: must be finite, got {text!r}")
        if positive and value <= 0:
            raise argparse.ArgumentTypeError(f"{name}: must be > 0, got {text!r}")
        if nonnegative and value < 0:
            raise argparse.ArgumentTypeError(f"{name}: must be >= 0, got {text!r}")
        return value
    return parse


def _count(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"count: not an integer: {text!r}")
    if value < 0:
        raise argparse.ArgumentTypeError(f"count: must be >= 0, got {text!r}")
    return value


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line on stderr, exit 2
        sys.stderr.write(f"error: {message}\n")
        sys.exit(2)


def build_parser():
    parser = _Parser(prog="halfcar.py", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    ev = sub.add_parser("evaluate", help="evaluate one operating point")
    ev.add_argument("--shape", choices=SHAPES, default="trapezoid")
    ev.add_argument("--height", type=_finite("height", nonnegative=True), default=0.015)
    ev.add_argument("--width", type=_finite("width", positive=True), default=0.5)
    ev.add_argument("--spacing", type=_finite("spacing", nonnegative=True), default=0.5)
    ev.add_argument("--ramp", type=_finite("ramp", nonnegative=True), default=0.0,
                    help="trapezoid ramp length r (m); 0 = default w/3")
    ev.add_argument("--count", type=_count, default=0)
    ev.add_argument("--unevenness-amplitude", type=_finite("unevenness-amplitude", nonnegative=True), default=0.001)
    ev.add_argument("--unevenness-wavelength", type=_finite("unevenness-wavelength", positive=True), default=2.0)
    ev.add_argument("--speed", type=_finite("speed", positive=True), required=True)
    ev.add_argument("--damping-front", type=_finite("damping-front", positive=True), required=True)
    ev.add_argument("--damping-rear", type=_finite("damping-rear", positive=True), required=True)
    ev.add_argument("--horizon", type=_finite("horizon", positive=True), default=DEFAULT_HORIZON)
    ev.add_argument("--dt", type=_finite("dt", positive=True), default=DEFAULT_DT)
    ev.add_argument("--settle", type=_finite("settle", nonnegative=True), default=DEFAULT_SETTLE)
    ev.add_argument("--method", choices=("rk4", "solve_ivp"), default="rk4")
    ev.add_argument("--json", action="store_true", help="print one JSON object")

    be = sub.add_parser("bench", help="time the vectorised RK4 and solve_ivp")
    be.add_argument("--population", type=int, default=30)
    be.add_argument("--horizon", type=_finite("horizon", positive=True), default=DEFAULT_HORIZON)
    be.add_argument("--repeats", type=int, default=3)
    be.add_argument("--dt", type=_finite("dt", positive=True), default=DEFAULT_DT)
    be.add_argument("--seed", type=int, default=1)
    be.add_argument("--no-solve-ivp", action="store_true", help="skip the solve_ivp timing")
    be.add_argument("--json", action="store_true")
    return parser


def cmd_evaluate(args) -> int:
    try:
        road = Road(shape=args.shape, height=args.height, width=args.width, spacing=args.spacing,
                    ramp=args.ramp or None, count=args.count, unevenness_amplitude=args.unevenness_amplitude,
                    unevenness_wavelength=args.unevenness_wavelength)
    except ValueError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    doc = evaluate(road, args.speed, args.damping_front, args.damping_rear, method=args.method,
                   dt=args.dt, horizon=args.horizon, settle=args.settle)
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"road {road}")
        print(f"v = {doc['speed_mps']} m/s, C_f2 = {doc['damping_front_ns_per_m']}, "
              f"C_r2 = {doc['damping_rear_ns_per_m']} N s/m, window {doc['window_s']:.4f} s")
        for name, value in doc["rms"].items():
            print(f"  rms {name:24s} {value:.6g}")
        print(f"  wheel_lift {doc['wheel_lift']}  objective {doc['objective']}  affinity {doc['affinity']}")
    return 0


def cmd_bench(args) -> int:
    if args.population < 1 or args.repeats < 1:
        sys.stderr.write("error: population and repeats must be >= 1\n")
        return 2
    rng = np.random.default_rng(args.seed)
    road = Road()  # default unbounded trapezoid field
    speed = rng.uniform(1.0, 60.0 / 3.6, args.population)
    C_f = rng.uniform(100.0, 2000.0, args.population)
    C_r = rng.uniform(100.0, 2000.0, args.population)
    n_steps = int(number_of_samples(args.horizon, args.dt))
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        simulate_rk4(road, speed, C_f, C_r, dt=args.dt, horizon=args.horizon)
        times.append(time.perf_counter() - t0)
    t_rk4 = float(np.median(times))
    doc = {
        "road": road.to_json(),
        "population": args.population,
        "horizon_s": args.horizon,
        "dt_s": args.dt,
        "steps": n_steps,
        "repeats": args.repeats,
        "rk4_population_call_s": t_rk4,
        "rk4_ns_per_step_per_antibody": t_rk4 / (n_steps * args.population) * 1e9,
        "rk4_ms_per_evaluation": t_rk4 / args.population * 1e3,
        "rk4_all_repeats_s": times,
    }
    if not args.no_solve_ivp:
        t0 = time.perf_counter()
        simulate_solve_ivp(road, float(speed[0]), float(C_f[0]), float(C_r[0]), dt=args.dt, horizon=args.horizon)
        doc["solve_ivp_ms_per_evaluation"] = (time.perf_counter() - t0) * 1e3
    if args.json:
        print(json.dumps(doc))
    else:
        for key, value in doc.items():
            print(f"{key}: {value}")
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return cmd_evaluate(args) if args.command == "evaluate" else cmd_bench(args)


if __name__ == "__main__":
    sys.exit(main())

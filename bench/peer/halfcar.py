#!/usr/bin/env python3
"""Independent peer implementation of the speed-advisor half-car model (MODEL.md).

This is a straight NumPy/SciPy transcription of docs/model.md (the model as implemented), written without
looking at the Rust code so that the two can be cross-checked:

* 4-DOF nonlinear half-car (body heave, pitch, front and rear wheel hop) with the
  power-law spring F(d) = sgn(d) 100^(n-1) k |d|^n, asymmetric dampers and tyres that
  can lift off;
* road = bump field (trapezoid / half_sine / rectangular) + sinusoidal unevenness;
* classical fixed-step RK4, vectorised over a population of operating points
  (speed, C_f2, C_r2): one call integrates many antibodies at once;
* rms metrics over the evaluation window, the Eq. 19 objective and the affinity 1/F;
* ISO 2631-1 comfort at the seats (Wk / We weightings, MTVV, VDV, rms, crest factor), the
  safety margins (least tyre load ratio, largest |deflection|) and the comfort objective J;
* a SciPy ``solve_ivp`` (RK45) path for a single operating point as a cross-check.

Command line:

    python bench/peer/halfcar.py evaluate --shape trapezoid --speed 8 \
        --damping-front 900 --damping-rear 700 --json
    python bench/peer/halfcar.py evaluate --shape half_sine --count 6 --speed 8 \
        --damping-front 900 --damping-rear 700 --objective comfort --seat-positions 0.1,-0.8 \
        --mtvv-limit 3.0 --speed-min 1.3889 --speed-max 16.667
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
from scipy.signal import sosfilt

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
    comfort: dict | None = None  # ComfortStream.result(): seats_m (S,), mtvv/vdv/rms/crest (S, P)
    min_tyre_ratio: np.ndarray | None = None  # (2, P) least F_1 / static load [front, rear]
    max_deflection: np.ndarray | None = None  # (2, P) largest |suspension deflection| [m]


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
# Comfort (ISO 2631-1 at the seats) and safety margins (MODEL.md "Comfort and safety")
# ---------------------------------------------------------------------------------------

DEFAULT_SEATS_M = (0.10, -0.80)  # seat positions p, forward of the CG (+ towards the front axle) [m]
PITCH_SEAT_FACTOR_M = 0.4  # k_theta, ISO 2631-1 seat factor for pitch [m/rad]
MTVV_WINDOW_S = 1.0  # running rms window of the MTVV [s]
COMFORT_EPSILON = 0.01  # weight of MTVV/M in the feasible J
DEFAULT_SPEED_MIN_MPS = 5.0 / 3.6  # v_lo default: bounds.speed_min_mps (5 km/h)
DEFAULT_SPEED_MAX_MPS = 60.0 / 3.6  # v_hi default: bounds.speed_max_mps (60 km/h)

_Q12 = 1.0 / math.sqrt(2.0)  # Q1 = Q2 of the band limits
# ISO 2631-1 / ISO 8041 weighting parameters (Hz and quality factors). Wk has the upward
# step section, We has none.
WEIGHTINGS = {
    "Wk": {"f1": 0.4, "f2": 100.0, "f3": 12.5, "f4": 12.5, "Q4": 0.63,
           "f5": 2.37, "Q5": 0.91, "f6": 3.35, "Q6": 0.91},
    "We": {"f1": 0.4, "f2": 100.0, "f3": 1.0, "f4": 1.0, "Q4": 0.63},
}


def weighting_sections(name: str):
    """The analog sections of weighting ``name`` ('Wk' or 'We') in the order h, l, t, s, each
    as (B, A): numerator and denominator coefficients of s^0, s^1, s^2 (H = B(s)/A(s))."""
    try:
        p = WEIGHTINGS[name]
    except KeyError:
        raise ValueError(f"weighting must be one of {', '.join(WEIGHTINGS)}, got {name!r}") from None
    w = {key: 2.0 * math.pi * value for key, value in p.items() if key.startswith("f")}
    w1, w2, w3, w4 = w["f1"], w["f2"], w["f3"], w["f4"]
    sections = [
        # high-pass s^2 / (s^2 + w1 s/Q1 + w1^2)
        ((0.0, 0.0, 1.0), (w1 * w1, w1 / _Q12, 1.0)),
        # low-pass w2^2 / (s^2 + w2 s/Q2 + w2^2)
        ((w2 * w2, 0.0, 0.0), (w2 * w2, w2 / _Q12, 1.0)),
        # transition (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)
        ((1.0, 1.0 / w3, 0.0), (1.0, 1.0 / (p["Q4"] * w4), 1.0 / (w4 * w4))),
    ]
    if "f5" in p:
        # upward step (w5/w6)^2 (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2)
        w5, w6 = w["f5"], w["f6"]
        gain = (w5 / w6) ** 2
        sections.append(((gain, gain / (p["Q5"] * w5), gain / (w5 * w5)),
                         (1.0, 1.0 / (p["Q6"] * w6), 1.0 / (w6 * w6))))
    return sections


def analog_weighting_response(name: str, f_hz):
    """Complex frequency response of the analog weighting at frequencies f_hz [Hz]."""
    s = 2j * math.pi * np.asarray(f_hz, dtype=float)
    H = np.ones(s.shape, dtype=complex)
    for B, A in weighting_sections(name):
        H *= (B[0] + B[1] * s + B[2] * s * s) / (A[0] + A[1] * s + A[2] * s * s)
    return H


def bilinear_biquad(B, A, dt: float):
    """One analog section B(s)/A(s) (coefficients of s^0, s^1, s^2) discretised by the bilinear
    transform s = (2/dt)(1 - z^-1)/(1 + z^-1) without prewarping: a second-order-section row
    [b0, b1, b2, 1, a1, a2] (coefficients of z^0, z^-1, z^-2, normalised to a0 = 1)."""
    K = 2.0 / dt

    def z_poly(c):  # c0 (1+z^-1)^2 + c1 K (1-z^-1)(1+z^-1) + c2 K^2 (1-z^-1)^2
        c0, c1, c2 = c
        return np.array([c0 + c1 * K + c2 * K * K, 2.0 * (c0 - c2 * K * K), c0 - c1 * K + c2 * K * K])

    b, a = z_poly(B), z_poly(A)
    return np.concatenate([b / a[0], a / a[0]])


def weighting_sos(name: str, dt: float) -> np.ndarray:
    """The digital weighting as second-order sections (n_sections, 6), sections h, l, t, s."""
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError("dt must be > 0")
    return np.array([bilinear_biquad(B, A, dt) for B, A in weighting_sections(name)])


def apply_weighting(name: str, signal, dt: float, axis: int = 0):
    """Weight a sampled signal (from zero filter state) along ``axis``; samples dt apart [s]."""
    return sosfilt(weighting_sos(name, dt), np.asarray(signal, dtype=float), axis=axis)


def mtvv_samples(dt: float) -> int:
    """n = round(1 s / dt) samples of the MTVV window (half away from zero, at least 1)."""
    return max(1, int(math.floor(MTVV_WINDOW_S / dt + 0.5)))


def seat_vertical_acceleration(xb_dd, theta, theta_d, theta_dd, seats_m):
    """a_z(p) = xb_dd - p (theta_dd cos theta - theta_d^2 sin theta) [m/s^2] at each seat p [m]
    (the second derivative of x_b - p sin theta). Inputs (K, P), result (K, S, P)."""
    seats = np.asarray(seats_m, dtype=float).reshape(1, -1, 1)
    pitch = theta_dd * np.cos(theta) - theta_d * theta_d * np.sin(theta)
    return xb_dd[:, None, :] - seats * pitch[:, None, :]


class ComfortStream:
    """Streaming ISO 2631-1 figures for S seats of a population of P members, fed chunk by
    chunk of samples (no stored time series): MTVV, VDV, rms of e and crest factor per seat.

    e_k = a_wz,k^2 + a_wtheta,k^2 with a_wz = Wk(a_z) and a_wtheta = k_theta We(theta_dd).
    Samples outside a member's window (``inside`` False) count in no figure; the filters and
    the running window still advance over them (they only ever follow the window's end)."""

    def __init__(self, seats_m, n_pop: int, dt: float):
        self.seats_m = np.asarray(seats_m, dtype=float).reshape(-1)
        if self.seats_m.size == 0 or not np.all(np.isfinite(self.seats_m)):
            raise ValueError("seat positions must be a non-empty list of finite numbers (m)")
        self.dt = float(dt)
        S = self.seats_m.size
        self.sos_k = weighting_sos("Wk", dt)
        self.sos_e = weighting_sos("We", dt)
        self.state_k = np.zeros((self.sos_k.shape[0], 2, S, n_pop))
        self.state_e = np.zeros((self.sos_e.shape[0], 2, n_pop))
        self.n_window = mtvv_samples(dt)
        self.history = np.zeros((self.n_window, S, n_pop))  # e of the last n samples (0 before the window)
        self.max_mean_e = np.zeros((S, n_pop))  # max over k of the 1 s running mean of e
        self.sum_e = np.zeros((S, n_pop))
        self.sum_fourth = np.zeros((S, n_pop))  # sum of a_wz^4 + a_wtheta^4
        self.sum_z2 = np.zeros((S, n_pop))
        self.max_abs_z = np.zeros((S, n_pop))
        self.count = np.zeros(n_pop, dtype=np.int64)

    def feed(self, xb_dd, theta, theta_d, theta_dd, inside):
        """One chunk of K samples, arrays (K, P): body heave acceleration [m/s^2], pitch [rad],
        pitch rate [rad/s], pitch acceleration [rad/s^2], and whether each sample is inside
        the member's window."""
        a_z = seat_vertical_acceleration(xb_dd, theta, theta_d, theta_dd, self.seats_m)
        a_wz, self.state_k = sosfilt(self.sos_k, a_z, axis=0, zi=self.state_k)
        w_pitch, self.state_e = sosfilt(self.sos_e, np.asarray(theta_dd, dtype=float), axis=0, zi=self.state_e)
        self.accumulate(a_wz, PITCH_SEAT_FACTOR_M * w_pitch, inside)

    def accumulate(self, a_wz, a_wtheta, inside):
        """Weighted signals of one chunk: a_wz (K, S, P) [m/s^2], a_wtheta (K, P) [m/s^2]
        (already times k_theta), inside (K, P) bool."""
        a_wz = np.asarray(a_wz, dtype=float)
        a_wtheta = np.asarray(a_wtheta, dtype=float)[:, None, :]
        inside = np.asarray(inside, dtype=bool)
        mask = inside[:, None, :]
        K, n = a_wz.shape[0], self.n_window
        z2 = a_wz * a_wz
        t2 = a_wtheta * a_wtheta
        e = z2 + t2
        # running 1 s sums: the window ending at chunk sample j covers ext[j+1 .. n+j]
        ext = np.concatenate([self.history, e], axis=0)
        c = np.concatenate([np.zeros((1,) + ext.shape[1:]), np.cumsum(ext, axis=0)], axis=0)
        window_sum = np.maximum(c[n + 1:n + K + 1] - c[1:K + 1], 0.0)
        self.history = ext[-n:]
        self.max_mean_e = np.maximum(self.max_mean_e, np.where(mask, window_sum, 0.0).max(axis=0) / n)
        self.sum_e += np.where(mask, e, 0.0).sum(axis=0)
        self.sum_fourth += np.where(mask, z2 * z2 + t2 * t2, 0.0).sum(axis=0)
        self.sum_z2 += np.where(mask, z2, 0.0).sum(axis=0)
        self.max_abs_z = np.maximum(self.max_abs_z, np.where(mask, np.abs(a_wz), 0.0).max(axis=0))
        self.count += inside.sum(axis=0)

    def result(self) -> dict:
        """Per seat and member (S, P): mtvv [m/s^2], vdv [m/s^1.75], rms [m/s^2], crest factor [-]
        (NaN where the weighted vertical acceleration is identically 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            mean_z2 = self.sum_z2 / self.count
            return {
                "seats_m": self.seats_m.copy(),
                "mtvv": np.sqrt(self.max_mean_e),
                "vdv": (self.sum_fourth * self.dt) ** 0.25,
                "rms": np.sqrt(self.sum_e / self.count),
                "crest": self.max_abs_z / np.sqrt(mean_z2),
            }


@dataclass(frozen=True)
class Limits:
    """Constraints of the comfort objective (MODEL.md defaults)."""

    mtvv_mps2: float = 3.0  # M: worst-seat MTVV limit [m/s^2]
    min_tyre_load_ratio: float = 0.1  # r: least tyre load ratio [-]
    max_deflection_m: float = 0.08  # delta: largest |suspension deflection| [m]

    def __post_init__(self):
        for name in ("mtvv_mps2", "min_tyre_load_ratio", "max_deflection_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def violation(worst_mtvv, min_tyre_ratio, max_deflection, limits: Limits = Limits()):
    """V = max(0, MTVV/M - 1) + sum over both axles of max(0, 1 - ratio/r) and
    max(0, defl/delta - 1). worst_mtvv (P,), min_tyre_ratio and max_deflection (2, P)."""
    worst_mtvv = np.asarray(worst_mtvv, dtype=float)
    V = np.maximum(0.0, worst_mtvv / limits.mtvv_mps2 - 1.0)
    V = V + np.maximum(0.0, 1.0 - np.asarray(min_tyre_ratio, dtype=float) / limits.min_tyre_load_ratio).sum(axis=0)
    V = V + np.maximum(0.0, np.asarray(max_deflection, dtype=float) / limits.max_deflection_m - 1.0).sum(axis=0)
    return V


def comfort_objective(speed, worst_mtvv, V, speed_min: float, speed_max: float, limits: Limits = Limits()):
    """J and feasibility (V = 0): J = v_hi/v + eps MTVV/M if feasible, else v_hi/v_lo + 1 + eps + V."""
    speed = np.asarray(speed, dtype=float)
    V = np.asarray(V, dtype=float)
    feasible = V == 0.0
    J = np.where(feasible, speed_max / speed + COMFORT_EPSILON * np.asarray(worst_mtvv, dtype=float) / limits.mtvv_mps2,
                 speed_max / speed_min + 1.0 + COMFORT_EPSILON + V)
    return J, feasible


# ---------------------------------------------------------------------------------------
# Fixed-step RK4, vectorised over a population
# ---------------------------------------------------------------------------------------


def simulate_rk4(road: Road, speed, C_f, C_r, *, dt: float = DEFAULT_DT, horizon: float = DEFAULT_HORIZON,
                 settle: float = DEFAULT_SETTLE, veh: Vehicle = DEFAULT_VEHICLE, x0=None,
                 chunk: int = 2000, record: bool = False, seats_m=DEFAULT_SEATS_M):
    """Integrate a population of operating points (arrays of shape (P,)) with classical RK4.

    All antibodies are stepped together up to the longest window; samples beyond an
    antibody's own window are masked out of its metrics. The comfort figures at the seats
    ``seats_m`` and the safety margins are accumulated chunk by chunk. With ``record=True``
    the sampled metric signals (n_max, 6, P) and states (n_max, 8, P) are returned as well
    (for tests).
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
    min_ratio = np.full((2, n_pop), np.inf)
    max_defl = np.zeros((2, n_pop))
    comfort = ComfortStream(seats_m, n_pop, dt)
    signals = np.empty((chunk, 6, n_pop))  # metric signals of one chunk of samples
    tyres = np.empty((chunk, 2, n_pop))  # tyre forces of one chunk of samples
    pitch = np.empty((chunk, 3, n_pop))  # theta, theta_d, theta_dd of one chunk of samples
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
            pitch[j, 0] = x[TH]
            pitch[j, 1] = x[TH_D]
            pitch[j, 2] = k1[TH_D]
            if record:
                rec_states[start + j] = x
        K = stop - start
        sig = signals[:K]
        inside = (steps[:, None] + 1) <= n_samples[None, :]  # sample index 1..n within own window
        sum_sq += np.einsum("kmp,kp->mp", sig * sig, inside)
        # wheel lift: any sampled tyre force <= 0 inside the window
        tyre_min = tyres[:K].min(axis=1)
        min_tyre = np.minimum(min_tyre, np.where(inside, tyre_min, np.inf).min(axis=0))
        # safety margins and comfort, over the samples inside each member's window
        inside_axle = inside[:, None, :]
        ratio = tyres[:K] / ax.static_tyre_load[None]
        min_ratio = np.minimum(min_ratio, np.where(inside_axle, ratio, np.inf).min(axis=0))
        max_defl = np.maximum(max_defl, np.where(inside_axle, np.abs(sig[:, 1:3]), 0.0).max(axis=0))
        comfort.feed(sig[:, 5], pitch[:K, 0], pitch[:K, 1], pitch[:K, 2], inside)
        if record:
            rec_signals[start:stop] = sig
    result = SimulationResult(
        rms=np.sqrt(sum_sq / n_samples[None, :]),
        wheel_lift=min_tyre <= 0.0,
        window=T,
        samples=n_samples,
        comfort=comfort.result(),
        min_tyre_ratio=min_ratio,
        max_deflection=max_defl,
    )
    if record:
        return result, rec_signals, rec_states
    return result


# ---------------------------------------------------------------------------------------
# Cross-check: adaptive RK45 (scipy.integrate.solve_ivp) for one operating point
# ---------------------------------------------------------------------------------------


def simulate_solve_ivp(road: Road, speed: float, C_f: float, C_r: float, *, dt: float = DEFAULT_DT,
                       horizon: float = DEFAULT_HORIZON, settle: float = DEFAULT_SETTLE,
                       veh: Vehicle = DEFAULT_VEHICLE, rtol: float = 1e-8, atol: float = 1e-11,
                       seats_m=DEFAULT_SEATS_M):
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
    comfort = ComfortStream(seats_m, 1, dt)
    comfort.feed(sig[5][:, None], states[TH][:, None], states[TH_D][:, None], dx[TH_D][:, None],
                 np.ones((n, 1), dtype=bool))
    return SimulationResult(
        rms=np.sqrt(np.mean(sig * sig, axis=1))[:, None],
        wheel_lift=np.array([wheel_lift]),
        window=np.array([T]),
        samples=np.array([n]),
        comfort=comfort.result(),
        min_tyre_ratio=(aux.tyre / ax.static_tyre_load).min(axis=1)[:, None],
        max_deflection=np.abs(aux.deflection).max(axis=1)[:, None],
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


OBJECTIVE_MODES = ("comfort", "paper")


def _take(res: SimulationResult, members) -> dict:
    """The per-member arrays of a simulation result for the given member indices."""
    return {
        "rms": res.rms[:, members], "wheel_lift": res.wheel_lift[members], "window": res.window[members],
        "mtvv": res.comfort["mtvv"][:, members], "vdv": res.comfort["vdv"][:, members],
        "seat_rms": res.comfort["rms"][:, members], "crest": res.comfort["crest"][:, members],
        "min_tyre_ratio": res.min_tyre_ratio[:, members], "max_deflection": res.max_deflection[:, members],
    }


def evaluate_population(road: Road, speed, C_f, C_r, *, method: str = "rk4", include_reference: bool = True,
                        seats_m=DEFAULT_SEATS_M, limits: Limits = Limits(),
                        speed_min: float = DEFAULT_SPEED_MIN_MPS, speed_max: float = DEFAULT_SPEED_MAX_MPS,
                        **kwargs):
    """Metrics, objectives and affinity for a population.

    With method 'rk4' the reference operating point is integrated in the same vectorised
    call as the population (as an extra member). Returns a dict of arrays: the rms metrics
    (6, P), the comfort figures per seat (S, P) ``mtvv``, ``vdv``, ``seat_rms``, ``crest``
    and ``worst_mtvv`` (P,), the safety margins (2, P) ``min_tyre_ratio`` and
    ``max_deflection``, the violation V, ``feasible`` and the comfort objective ``J``
    (speed_min, speed_max are its v_lo, v_hi [m/s]); with the reference also Eq. 19's
    ``objective`` F and ``affinity`` 1/F.
    """
    speed, C_f, C_r = _as_population(speed, C_f, C_r)
    if not (math.isfinite(speed_min) and math.isfinite(speed_max) and 0 < speed_min <= speed_max):
        raise ValueError(f"speed bounds must satisfy 0 < speed_min <= speed_max, got {speed_min}, {speed_max}")
    kwargs["seats_m"] = seats_m
    n = speed.size
    if method == "rk4":
        if include_reference:
            res = simulate_rk4(road, np.append(speed, REFERENCE_SPEED), np.append(C_f, REFERENCE_DAMPING),
                               np.append(C_r, REFERENCE_DAMPING), **kwargs)
            ref = res.rms[:, -1]
        else:
            res = simulate_rk4(road, speed, C_f, C_r, **kwargs)
            ref = None
        out = _take(res, slice(0, n))
    elif method == "solve_ivp":
        parts = [_take(simulate_solve_ivp(road, v, cf, cr, **kwargs), slice(0, 1))
                 for v, cf, cr in zip(speed, C_f, C_r)]
        out = {key: np.concatenate([p[key] for p in parts], axis=-1) for key in parts[0]}
        ref = None
        if include_reference:
            ref = simulate_solve_ivp(road, REFERENCE_SPEED, REFERENCE_DAMPING, REFERENCE_DAMPING, **kwargs).rms[:, 0]
    else:
        raise ValueError(f"method must be rk4 or solve_ivp, got {method!r}")
    out.update(speed=speed, C_f=C_f, C_r=C_r, seats_m=np.asarray(seats_m, dtype=float).reshape(-1))
    out["worst_mtvv"] = out["mtvv"].max(axis=0)
    out["violation"] = violation(out["worst_mtvv"], out["min_tyre_ratio"], out["max_deflection"], limits)
    out["J"], out["feasible"] = comfort_objective(speed, out["worst_mtvv"], out["violation"], speed_min, speed_max,
                                                  limits)
    if ref is not None:
        F = objective(out["rms"], ref)
        out.update(reference_rms=ref, objective=F, affinity=affinity(F))
    return out


def evaluate(road: Road, speed: float, C_f: float, C_r: float, *, method: str = "rk4",
             objective_mode: str = "comfort", **kwargs) -> dict:
    """One operating point, as the JSON document of the CLI (the keys of `speed-advisor
    evaluate --json`): ``objective`` is J in comfort mode and F in paper mode, and
    ``paper_objective`` is F always; ``affinity`` is 1/objective."""
    if objective_mode not in OBJECTIVE_MODES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVE_MODES)}, got {objective_mode!r}")
    out = evaluate_population(road, speed, C_f, C_r, method=method, **kwargs)

    def number(value):
        value = float(value)
        return value if math.isfinite(value) else None  # e.g. a flat road: F = 0/0

    F = float(out["objective"][0])
    chosen = float(out["J"][0]) if objective_mode == "comfort" else F
    return {
        "road": road.to_json(),
        "speed_mps": float(speed),
        "damping_front_ns_per_m": float(C_f),
        "damping_rear_ns_per_m": float(C_r),
        "window_s": float(out["window"][0]),
        "rms": {name: float(out["rms"][i, 0]) for i, name in enumerate(METRICS)},
        "wheel_lift": bool(out["wheel_lift"][0]),
        "objective_mode": objective_mode,
        "objective": number(chosen),
        "affinity": number(affinity(chosen)),
        "paper_objective": number(F),
        "comfort": {
            "seats": [
                {"position_m": float(p), "mtvv_mps2": float(out["mtvv"][i, 0]), "vdv_mps1_75": float(out["vdv"][i, 0]),
                 "rms_mps2": float(out["seat_rms"][i, 0]), "crest_factor": number(out["crest"][i, 0])}
                for i, p in enumerate(out["seats_m"])
            ],
            "worst_mtvv_mps2": float(out["worst_mtvv"][0]),
        },
        "safety": {
            "min_tyre_load_ratio_front": float(out["min_tyre_ratio"][0, 0]),
            "min_tyre_load_ratio_rear": float(out["min_tyre_ratio"][1, 0]),
            "max_deflection_front_m": float(out["max_deflection"][0, 0]),
            "max_deflection_rear_m": float(out["max_deflection"][1, 0]),
        },
        "violation": float(out["violation"][0]),
        "feasible": bool(out["feasible"][0]),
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


def _seat_list(text):
    """A comma-separated list of seat positions [m], e.g. '0.1,-0.8'."""
    parse = _finite("seat-positions")
    return tuple(parse(item) for item in text.split(","))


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
    ev.add_argument("--objective", choices=OBJECTIVE_MODES, default="comfort",
                    help="what 'objective' reports: J (comfort) or Eq. 19's F (paper)")
    ev.add_argument("--speed-min", type=_finite("speed-min", positive=True), default=DEFAULT_SPEED_MIN_MPS,
                    help="v_lo of J (m/s)")
    ev.add_argument("--speed-max", type=_finite("speed-max", positive=True), default=DEFAULT_SPEED_MAX_MPS,
                    help="v_hi of J (m/s)")
    ev.add_argument("--seat-positions", type=_seat_list, default=DEFAULT_SEATS_M,
                    help="comma-separated seat positions forward of the CG (m)")
    ev.add_argument("--mtvv-limit", type=_finite("mtvv-limit", positive=True), default=Limits.mtvv_mps2,
                    help="worst-seat MTVV limit M (m/s^2)")
    ev.add_argument("--min-tyre-load-ratio", type=_finite("min-tyre-load-ratio", positive=True),
                    default=Limits.min_tyre_load_ratio, help="least tyre load ratio r")
    ev.add_argument("--max-deflection", type=_finite("max-deflection", positive=True),
                    default=Limits.max_deflection_m, help="largest |suspension deflection| (m)")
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
        limits = Limits(mtvv_mps2=args.mtvv_limit, min_tyre_load_ratio=args.min_tyre_load_ratio,
                        max_deflection_m=args.max_deflection)
        if args.speed_min > args.speed_max:
            raise ValueError(f"speed-min ({args.speed_min}) must not exceed speed-max ({args.speed_max})")
    except ValueError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    doc = evaluate(road, args.speed, args.damping_front, args.damping_rear, method=args.method,
                   objective_mode=args.objective, seats_m=args.seat_positions, limits=limits,
                   speed_min=args.speed_min, speed_max=args.speed_max,
                   dt=args.dt, horizon=args.horizon, settle=args.settle)
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"road {road}")
        print(f"v = {doc['speed_mps']} m/s, C_f2 = {doc['damping_front_ns_per_m']}, "
              f"C_r2 = {doc['damping_rear_ns_per_m']} N s/m, window {doc['window_s']:.4f} s")
        for name, value in doc["rms"].items():
            print(f"  rms {name:24s} {value:.6g}")
        for seat in doc["comfort"]["seats"]:
            print(f"  seat {seat['position_m']:+.3f} m: MTVV {seat['mtvv_mps2']:.4g} m/s^2, "
                  f"VDV {seat['vdv_mps1_75']:.4g} m/s^1.75, rms {seat['rms_mps2']:.4g} m/s^2, "
                  f"crest {seat['crest_factor']}")
        sf = doc["safety"]
        print(f"  tyre load ratio min front {sf['min_tyre_load_ratio_front']:.4g} rear "
              f"{sf['min_tyre_load_ratio_rear']:.4g}; |deflection| max front {sf['max_deflection_front_m']:.4g} "
              f"rear {sf['max_deflection_rear_m']:.4g} m")
        print(f"  wheel_lift {doc['wheel_lift']}  violation {doc['violation']:.4g}  feasible {doc['feasible']}")
        print(f"  objective ({doc['objective_mode']}) {doc['objective']}  affinity {doc['affinity']}  "
              f"paper objective {doc['paper_objective']}")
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

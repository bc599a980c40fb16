"""Sensors at their own rates with noise, bias and latency, seeded and deterministic (docs/navigation.md).

Each sensor is a small class whose constructor takes its figures (SI units; the
defaults are class figures of the named parts, sources in the class docstrings
and docs/navigation.md), ``reset(rng)`` draws its turn-on biases from a
``numpy.random.Generator`` and ``sample(truth)`` returns one reading (a float
array) or None (no reading: an outage, out of range).  A reading taken at the
sample time ``t_valid`` becomes available ``latency_s`` later.

:class:`SensorSuite` schedules them: fed the truth state once per control
period (``measure(t, x_true)``), it takes every sensor's samples that fall in
(t_prev, t] at the exact times ``t0 + i / rate_hz`` (integer counters, no drift),
from the truth interpolated between the two states it was given, and returns the
:class:`Measurement` objects whose availability time has come.  Every sensor has
its own random stream, spawned from one seed: changing one sensor's figures or
outages does not change the others' noise.

Truth between two control steps (:class:`TruthSample`): NED velocity linear,
position cubic Hermite, Euler angles and body rates linear.  The specific force
(what an accelerometer measures, f = V̇ + ω × V − g_body = R_bnᵀ (v̇_ned − g_ned))
is the finite difference of the NED velocity over the control period, rotated
into the body at the sample time: the accelerometer integrates to the truth's
velocity change over the period exactly (a delta-velocity IMU), whatever the
truth plant (wind, lags, mass mismatch) is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import scipy.optimize

from noe.errors import ConfigError, TerrainError
from noe.terrain.local import LocalTerrain
from noe.terrain.spline import _B, _DB
from noe.validate import finite_number, positive_number
from noe.vehicle import State, body_to_ned, velocity_ned

G_MPS2 = 9.80665
"""Standard gravity (m/s²), the IMU's and the filter's (the vehicle's ``HelicopterParams.g`` default)."""

TIME_EPS_S = 1e-9
"""Tolerance (s) when comparing sample and availability times with the loop's time."""

_VEL = slice(State.U, State.W + 1)
_RATES = slice(State.P, State.R + 1)
_POS = slice(State.N, State.D + 1)


def _nonneg(value, name: str) -> float:
    v = finite_number(value, name)
    if v < 0.0:
        raise ConfigError(f"{name} must be >= 0, got {value!r}")
    return v


# ---------------------------------------------------------------- truth at a sample time

@dataclass(frozen=True)
class TruthSample:
    """The truth at one sample time: what every sensor model reads (SI, NED/FRD)."""

    t: float  #: time (s)
    pos_ned: np.ndarray  #: position (m, NED)
    vel_ned: np.ndarray  #: ground velocity (m/s, NED)
    euler: np.ndarray  #: (φ, θ, ψ) (rad)
    rates: np.ndarray  #: body rates (p, q, r) (rad/s)
    specific_force: np.ndarray  #: accelerometer truth f (m/s², body FRD); +g up at rest, i.e. −g on z

    @property
    def R_bn(self) -> np.ndarray:
        """Body → NED rotation (3 × 3)."""
        return body_to_ned(*self.euler)


class TruthInterpolator:
    """The truth between the states x0 (at t0) and x1 (at t1), built once per control period (module docstring)."""

    def __init__(self, t0: float, x0: np.ndarray, t1: float, x1: np.ndarray, g: float = G_MPS2):
        self.t0, self.h = float(t0), float(t1) - float(t0)
        self.v0, self.v1 = velocity_ned(x0), velocity_ned(x1)
        self.a_ned = (self.v1 - self.v0) / self.h - np.array([0.0, 0.0, g])  # specific force in NED
        self.p0, self.p1 = np.array(x0[_POS], dtype=float), np.array(x1[_POS], dtype=float)
        self.e0 = np.array(x0[State.PHI:State.PSI + 1], dtype=float)
        self.de = np.array([_wrap(float(d)) for d in x1[State.PHI:State.PSI + 1] - self.e0])  # wrap_angle
        self.w0, self.w1 = np.array(x0[_RATES], dtype=float), np.array(x1[_RATES], dtype=float)
        self._pack = np.concatenate([[self.t0, self.h], self.p0, self.v0, self.p1, self.v1, self.e0, self.de,
                                     self.w0, self.w1, self.a_ned])

    def __call__(self, t: float) -> TruthSample:
        out = _interpolate(float(t), self._pack)
        return TruthSample(float(t), out[0:3], out[3:6], out[6:9], out[9:12], out[12:15])


@numba.njit(cache=True)
def _wrap(a):
    """noe.units.wrap_angle of one float: π − ((π − a) mod 2π) (numpy's and Python's float mod agree)."""
    return np.pi - ((np.pi - a) % (2.0 * np.pi))


@numba.njit(cache=True)
def _interpolate(t, pack):
    """TruthInterpolator at t as one (15,) array [pos, vel, euler, rates, specific force]: position cubic
    Hermite with the end velocities, the rest linear, f = R_bn(euler)ᵀ a_ned.  ``pack``: [t0, h, p0, v0,
    p1, v1, e0, de, w0, w1, a_ned] (TruthInterpolator._pack)."""
    t0, h = pack[0], pack[1]
    p0, v0, p1, v1 = pack[2:5], pack[5:8], pack[8:11], pack[11:14]
    e0, de, w0, w1, a_ned = pack[14:17], pack[17:20], pack[20:23], pack[23:26], pack[26:29]
    s = min(1.0, max(0.0, (t - t0) / h))
    s2, s3 = s * s, s * s * s
    c0, c1, c2, c3 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    out = np.empty(15)
    for i in range(3):
        out[i] = c0 * p0[i] + c1 * h * v0[i] + c2 * p1[i] + c3 * h * v1[i]
        out[3 + i] = (1.0 - s) * v0[i] + s * v1[i]
        out[6 + i] = e0[i] + s * de[i]
        out[9 + i] = (1.0 - s) * w0[i] + s * w1[i]
    out[8] = _wrap(out[8])
    sf, cf = math.sin(out[6]), math.cos(out[6])
    st, ct = math.sin(out[7]), math.cos(out[7])
    ss, cs = math.sin(out[8]), math.cos(out[8])
    # Rᵀ a with R = noe.vehicle.body_to_ned(φ, θ, ψ)
    out[12] = ct * cs * a_ned[0] + ct * ss * a_ned[1] + -st * a_ned[2]
    out[13] = (sf * st * cs - cf * ss) * a_ned[0] + (sf * st * ss + cf * cs) * a_ned[1] + sf * ct * a_ned[2]
    out[14] = (cf * st * cs + sf * ss) * a_ned[0] + (cf * st * ss - sf * cs) * a_ned[1] + cf * ct * a_ned[2]
    return out


def interpolate_truth(t: float, t0: float, x0: np.ndarray, t1: float, x1: np.ndarray,
                      g: float = G_MPS2) -> TruthSample:
    """The truth at t ∈ [t0, t1] between the states x0 (at t0) and x1 (at t1), see the module docstring."""
    return TruthInterpolator(t0, x0, t1, x1, g)(t)


def truth_at_rest(t: float, x: np.ndarray, g: float = G_MPS2) -> TruthSample:
    """The truth of state x at t with zero NED acceleration (the first sample, before any history)."""
    euler = np.array(x[State.PHI:State.PSI + 1], dtype=float)
    f_b = body_to_ned(*euler).T @ np.array([0.0, 0.0, -g])
    return TruthSample(float(t), np.array(x[_POS], dtype=float), velocity_ned(x), euler,
                       np.array(x[_RATES], dtype=float), f_b)


# ---------------------------------------------------------------- the sensors

class Sensor:
    """Common part: a name, a rate (Hz), a latency (s), the 1σ of each component, a random stream."""

    name = "sensor"
    first_sample_at_start = True  #: takes a sample at the start time t0 (the IMU does not: it needs a period)

    def __init__(self, rate_hz: float, latency_s: float):
        self.rate_hz = positive_number(rate_hz, f"{self.name}: rate_hz")
        self.latency_s = _nonneg(latency_s, f"{self.name}: latency_s")
        self.rng: np.random.Generator | None = None

    def reset(self, rng: np.random.Generator) -> None:
        """Take the random stream and draw the turn-on biases."""
        self.rng = rng

    def sample(self, truth: TruthSample) -> np.ndarray | None:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def sigma(self) -> np.ndarray:  # pragma: no cover - interface
        """The configured 1σ white noise of each component (units of the reading)."""
        raise NotImplementedError


class Gnss(Sensor):
    """GNSS position and velocity (u-blox M8/F9 class receiver, single-frequency, no RTK).

    Reading ``[n, e, d, v_n, v_e, v_d]`` (m, m/s, NED) with white noise of 1σ
    ``sigma_horizontal_m`` = 1.5 m per horizontal axis, ``sigma_vertical_m`` = 3 m,
    ``sigma_velocity_mps`` = 0.1 m/s; 10 Hz, 0.1 s latency (time of validity to
    output).  Sources: u-blox NEO-M8 data sheet (UBX-15031086): horizontal
    accuracy 2.5 m CEP, velocity 0.05 m/s, navigation update up to 10 Hz
    concurrent GNSS; ZED-F9P (UBX-17051259) 1.5 m CEP standalone.  The 1σ here
    are rounded up from those (CEP ≈ 1.18 σ) for a vibrating airframe, vertical
    about twice horizontal (typical VDOP/HDOP).  ``outages``: closed intervals
    [t0, t1] (s) with no fix (masking by terrain in a valley, jamming).
    """

    name = "gnss"

    def __init__(self, rate_hz: float = 10.0, latency_s: float = 0.1, sigma_horizontal_m: float = 1.5,
                 sigma_vertical_m: float = 3.0, sigma_velocity_mps: float = 0.1, outages=()):
        super().__init__(rate_hz, latency_s)
        self.sigma_horizontal_m = positive_number(sigma_horizontal_m, "gnss: sigma_horizontal_m")
        self.sigma_vertical_m = positive_number(sigma_vertical_m, "gnss: sigma_vertical_m")
        self.sigma_velocity_mps = positive_number(sigma_velocity_mps, "gnss: sigma_velocity_mps")
        parsed = []
        for k, span in enumerate(outages):
            try:
                a, b = (float(v) for v in span)
            except (TypeError, ValueError):
                raise ConfigError(f"gnss: outages[{k}] must be a pair (t0, t1) in s, got {span!r}") from None
            if not (math.isfinite(a) and math.isfinite(b) and a <= b):
                raise ConfigError(f"gnss: outages[{k}] must be finite with t0 <= t1, got {span!r}")
            parsed.append((a, b))
        self.outages = tuple(parsed)

    @property
    def sigma(self) -> np.ndarray:
        h, v, s = self.sigma_horizontal_m, self.sigma_vertical_m, self.sigma_velocity_mps
        return np.array([h, h, v, s, s, s])

    def in_outage(self, t: float) -> bool:
        """True if t (s) lies in a scheduled outage."""
        return any(a - TIME_EPS_S <= t <= b + TIME_EPS_S for a, b in self.outages)

    def sample(self, truth: TruthSample) -> np.ndarray | None:
        if self.in_outage(truth.t):
            return None
        clean = np.concatenate([truth.pos_ned, truth.vel_ned])
        return clean + self.sigma * self.rng.standard_normal(6)


def _pair3(a: float, b: float) -> np.ndarray:
    """[a, a, a, b, b, b] (np.repeat([a, b], 3) without its overhead: these run at the IMU's rate)."""
    return np.array([a, a, a, b, b, b], dtype=float)


class Imu(Sensor):
    """Gyroscope and accelerometer (MEMS, BMI088 class), reading ``[ω_x, ω_y, ω_z, f_x, f_y, f_z]`` (rad/s, m/s²).

    Each axis: reading = truth + bias + white noise; bias = turn-on bias
    (N(0, σ_b0²), drawn at reset) + random walk.  White noise per sample has
    1σ = density·√rate (rad/s/√Hz, m/s²/√Hz).  Defaults, BMI088 data sheet
    (BST-BMI088-DS001): gyro rate noise density 0.014 °/s/√Hz, accelerometer
    noise density ≈ 175 µg/√Hz; turn-on residual after a ground calibration
    0.1 °/s and 20 mg class (σ_b0 0.1 °/s, 0.05 m/s²); bias random walk
    1e-4 rad/s/√s and 1e-3 m/s²/√s, in-run instability of a few °/h over
    minutes (ADIS16470 class, 8 °/h and 13 µg, is 10× better: pass its
    figures, ARW 0.34 °/√h = 9.9e-5 rad/s/√Hz and VRW 0.037 m/s/√h =
    6.2e-4 m/s²/√Hz).  100 Hz, no latency: the filter's time base.
    """

    name = "imu"
    first_sample_at_start = False

    def __init__(self, rate_hz: float = 100.0, latency_s: float = 0.0,
                 gyro_noise_density: float = math.radians(0.014), accel_noise_density: float = 175e-6 * G_MPS2,
                 gyro_bias_sigma: float = math.radians(0.1), accel_bias_sigma: float = 0.05,
                 gyro_bias_walk: float = 1e-4, accel_bias_walk: float = 1e-3):
        super().__init__(rate_hz, latency_s)
        self.gyro_noise_density = _nonneg(gyro_noise_density, "imu: gyro_noise_density")
        self.accel_noise_density = _nonneg(accel_noise_density, "imu: accel_noise_density")
        self.gyro_bias_sigma = _nonneg(gyro_bias_sigma, "imu: gyro_bias_sigma")
        self.accel_bias_sigma = _nonneg(accel_bias_sigma, "imu: accel_bias_sigma")
        self.gyro_bias_walk = _nonneg(gyro_bias_walk, "imu: gyro_bias_walk")
        self.accel_bias_walk = _nonneg(accel_bias_walk, "imu: accel_bias_walk")
        self.bias = np.zeros(6)

    @property
    def sigma(self) -> np.ndarray:
        root = math.sqrt(self.rate_hz)
        return _pair3(self.gyro_noise_density * root, self.accel_noise_density * root)

    @property
    def bias_sigma(self) -> np.ndarray:
        """1σ of the turn-on biases [gyro ×3 (rad/s), accel ×3 (m/s²)]."""
        return _pair3(self.gyro_bias_sigma, self.accel_bias_sigma)

    @property
    def bias_walk(self) -> np.ndarray:
        """Bias random-walk densities [gyro ×3 (rad/s/√s), accel ×3 (m/s²/√s)]."""
        return _pair3(self.gyro_bias_walk, self.accel_bias_walk)

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.bias = self.bias_sigma * rng.standard_normal(6)

    def sample(self, truth: TruthSample) -> np.ndarray:
        self.bias = self.bias + self.bias_walk * math.sqrt(1.0 / self.rate_hz) * self.rng.standard_normal(6)
        clean = np.concatenate([truth.rates, truth.specific_force])
        return clean + self.bias + self.sigma * self.rng.standard_normal(6)


class Magnetometer(Sensor):
    """Magnetic heading ψ (rad), tilt-compensated and declination-corrected (Honeywell HMC5883L/ RM3100 class).

    Reading ψ + ``bias_rad`` + white noise of 1σ ``sigma_rad`` = 1° (HMC5883L data
    sheet: "1° to 2° compass heading accuracy"); 25 Hz, 10 ms latency.  The
    default bias is 0 (a calibrated installation); a non-zero one is not
    estimated by the filter (docs/navigation.md).
    """

    name = "mag"

    def __init__(self, rate_hz: float = 25.0, latency_s: float = 0.01, sigma_rad: float = math.radians(1.0),
                 bias_rad: float = 0.0):
        super().__init__(rate_hz, latency_s)
        self.sigma_rad = positive_number(sigma_rad, "mag: sigma_rad")
        self.bias_rad = finite_number(bias_rad, "mag: bias_rad")

    @property
    def sigma(self) -> np.ndarray:
        return np.array([self.sigma_rad])

    def sample(self, truth: TruthSample) -> np.ndarray:
        return np.array([_wrap(float(truth.euler[2]) + self.bias_rad + self.sigma_rad  # wrap_angle
                               * float(self.rng.standard_normal()))])


class Barometer(Sensor):
    """Barometric altitude h = −d (m) with a slowly drifting bias (MS5611 / BMP388 class).

    Reading h + bias + white noise of 1σ ``sigma_m`` = 0.3 m (MS5611 data sheet:
    resolution 0.012 mbar ≈ 0.1 m at the highest oversampling; rotor downwash
    and gusts triple it on a helicopter); bias = N(0, ``bias_sigma_m``² = 2²)
    at turn-on (QNH and temperature error) + random walk ``bias_walk`` =
    0.01 m/√s (weather: ≈ 1 hPa in 3 h ≈ 8 m is an upper bound).  25 Hz, 20 ms latency.
    """

    name = "baro"

    def __init__(self, rate_hz: float = 25.0, latency_s: float = 0.02, sigma_m: float = 0.3,
                 bias_sigma_m: float = 2.0, bias_walk: float = 0.01):
        super().__init__(rate_hz, latency_s)
        self.sigma_m = positive_number(sigma_m, "baro: sigma_m")
        self.bias_sigma_m = _nonneg(bias_sigma_m, "baro: bias_sigma_m")
        self.bias_walk = _nonneg(bias_walk, "baro: bias_walk")
        self.bias = 0.0

    @property
    def sigma(self) -> np.ndarray:
        return np.array([self.sigma_m])

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.bias = self.bias_sigma_m * float(rng.standard_normal())

    def sample(self, truth: TruthSample) -> np.ndarray:
        self.bias += self.bias_walk * math.sqrt(1.0 / self.rate_hz) * float(self.rng.standard_normal())
        return np.array([-truth.pos_ned[2] + self.bias + self.sigma_m * float(self.rng.standard_normal())])


def beam_direction(euler, beam: str) -> np.ndarray:
    """Unit beam direction in NED: body +z (``"body"``) or straight down (``"vertical"``)."""
    if beam == "vertical":
        return np.array([0.0, 0.0, 1.0])
    return body_to_ned(*euler)[:, 2].copy()


def ray_range(terrain, pos_ned, direction_ned, r_max: float, step_m: float = 0.5) -> float:
    """Range (m) along the ray pos + r·dir (NED, dir a unit vector) to its first crossing of the terrain, NaN if none.

    See :func:`ray_hit`."""
    return ray_hit(terrain, pos_ned, direction_ned, r_max, step_m)[0]


def ray_hit(terrain, pos_ned, direction_ned, r_max: float, step_m: float = 0.5) -> tuple[float, float, float]:
    """(range (m), dT/dn, dT/de at the hit) of the ray pos + r·dir's first crossing of the terrain; NaNs if none.

    The ray is marched in steps of ``step_m`` (m) for the first sign change of
    G(r) = altitude − T(n, e), which is then polished by Newton's method inside
    that bracket (Brent's if Newton leaves it) to 1e-6 m; a ray that starts
    below the ground, leaves the map or stays above it up to ``r_max`` has no range.

    On a :class:`~noe.terrain.LocalTerrain` (a bicubic grid: every flight's map) the march and Newton run
    compiled (:func:`_ray_hit_grid`, the same steps and the same spline); other surfaces, and the rare ray
    whose Newton leaves its bracket, take the generic path through the surface's methods.
    """
    grid = _compiled_grid(terrain)
    if grid is not None:
        pos = np.asarray(pos_ned, dtype=float)
        b = np.asarray(direction_ned, dtype=float)
        status, r, tn, te = _ray_hit_grid(*grid, pos[0], pos[1], pos[2], b[0], b[1], b[2], float(r_max),
                                          float(step_m))
        if status == _HIT:
            return r, tn, te
        if status == _NONE:
            return math.nan, math.nan, math.nan
    return _ray_hit_generic(terrain, pos_ned, direction_ned, r_max, step_m)


def _ray_hit_generic(terrain, pos_ned, direction_ned, r_max: float, step_m: float = 0.5):
    """:func:`ray_hit` through the surface's own (vectorised) elevation and gradient, any surface."""
    pos = np.asarray(pos_ned, dtype=float)
    b = np.asarray(direction_ned, dtype=float)
    none = (math.nan, math.nan, math.nan)

    def clearance(r):
        return -(pos[2] + r * b[2]) - terrain.elevation(pos[0] + r * b[0], pos[1] + r * b[1])

    try:
        r_all = np.minimum(np.arange(0, int(math.ceil(r_max / step_m)) + 1) * step_m, r_max)
        # March first to 20 m past the crossing a level surface 5 m below the vehicle would give (most rays
        # end there), then on.
        near = min(r_all.size, 2 + int(math.ceil(40.0 / step_m)))
        g = np.asarray(clearance(r_all[:near]))
        if g[0] <= 0.0:
            return none
        r = r_all[:near]
        below = np.flatnonzero(g <= 0.0)
        if below.size == 0 and near < r_all.size:
            r = r_all[near - 1:]
            g = np.asarray(clearance(r))
            below = np.flatnonzero(g <= 0.0)
        if below.size == 0:
            return none
        k = int(below[0])
        lo, hi = float(r[k - 1]), float(r[k])
        g_lo, g_hi = float(g[k - 1]), float(g[k])
        rr = lo + (hi - lo) * g_lo / (g_lo - g_hi)  # regula falsi start, then Newton inside the bracket
        for _ in range(8):
            h, tn, te = terrain.elevation_and_gradient(pos[0] + rr * b[0], pos[1] + rr * b[1])
            gr = -(pos[2] + rr * b[2]) - h
            slope = -b[2] - (tn * b[0] + te * b[1])
            step = -gr / slope if slope != 0.0 else math.inf
            if abs(step) < 1e-6:
                return rr + step, tn, te
            if not lo <= rr + step <= hi:
                break
            rr += step
        rr = float(scipy.optimize.brentq(clearance, lo, hi, xtol=1e-9))
        tn, te = terrain.gradient(pos[0] + rr * b[0], pos[1] + rr * b[1])
        return rr, tn, te
    except TerrainError:
        return none


_NONE, _HIT, _FALLBACK = 0, 1, 2
""":func:`_ray_hit_grid`'s status: no range, a range, Newton left its bracket (the generic path finishes)."""


def _compiled_grid(terrain):
    """The arguments of :func:`_ray_hit_grid` describing ``terrain``'s spline, or None if it is not a plain
    :class:`~noe.terrain.LocalTerrain` (a subclass may override the elevation)."""
    if type(terrain) is not LocalTerrain:
        return None
    g = terrain._grid
    n_min, n_max, e_min, e_max = terrain.bounds
    return (g.coef, g.x0, g.y0, g._inv_h, g.shape[0] - 2, g.shape[1] - 2, n_min, n_max, e_min, e_max)


def elevation_or_nan(terrain, n: float, e: float) -> float:
    """terrain.elevation(n, e) (m), NaN off the map; compiled (:func:`_spline_at`) on a LocalTerrain."""
    grid = _compiled_grid(terrain)
    if grid is None:
        try:
            return float(terrain.elevation(n, e))
        except TerrainError:
            return math.nan
    n, e = float(n), float(e)
    if not _inside(*grid[6:], n, e):
        return math.nan
    return _spline_at(*grid[:6], n, e)[0]


def elevation_at(terrain, n: float, e: float) -> float:
    """terrain.elevation(n, e) (m) as a float: compiled (:func:`spline_value`) on a plain LocalTerrain inside its
    bounds, else the surface's own lookup (which raises TerrainError off the map, as before)."""
    grid = _compiled_grid(terrain)
    n, e = float(n), float(e)
    if grid is None or not _inside(*grid[6:], n, e):
        return float(terrain.elevation(n, e))
    return spline_value(*grid[:6], n, e)


def elevations(terrain, n: np.ndarray, e: np.ndarray) -> np.ndarray:
    """terrain.elevation(n, e) (m) at flat float64 arrays: compiled (:func:`_spline_values`) on a plain
    LocalTerrain with every point inside its bounds, else the surface's own (vectorised) lookup, which raises
    TerrainError off the map as before."""
    grid = _compiled_grid(terrain)
    if grid is not None:
        out = np.empty(n.shape[0])
        if _spline_values(*grid, n, e, out):
            return out
    return np.asarray(terrain.elevation(n, e), dtype=float)


def chord_clearance(terrain, p_from, p_to, w: np.ndarray):
    """(least clearance −d − T(n, e) (m), T at the chord's end (m)) over the points p_from (1 − w) + p_to w of the
    chord between the NED positions ``p_from`` and ``p_to`` (3,), compiled on a plain LocalTerrain; None on
    another surface or if a point is off the map (the caller's numpy path then answers, or raises)."""
    grid = _compiled_grid(terrain)
    if grid is None:
        return None
    least, end = _chord_clearance(*grid, float(p_from[0]), float(p_from[1]), float(p_from[2]), float(p_to[0]),
                                  float(p_to[1]), float(p_to[2]), w)
    return None if math.isnan(end) else (least, end)


@numba.njit(cache=True)
def _chord_clearance(coef, x0, y0, inv_h, last_i, last_j, n_min, n_max, e_min, e_max, n0, e0, d0, n1, e1, d1, w):
    """:func:`chord_clearance`'s sums: the chord points as numpy forms them (a (1 − w) + b w), (NaN, NaN) off
    the map."""
    least = math.inf
    end = math.nan
    for k in range(w.shape[0]):
        n = n0 * (1.0 - w[k]) + n1 * w[k]
        e = e0 * (1.0 - w[k]) + e1 * w[k]
        if not _inside(n_min, n_max, e_min, e_max, n, e):
            return math.nan, math.nan
    for k in range(w.shape[0]):
        n = n0 * (1.0 - w[k]) + n1 * w[k]
        e = e0 * (1.0 - w[k]) + e1 * w[k]
        d = d0 * (1.0 - w[k]) + d1 * w[k]
        end = spline_value(coef, x0, y0, inv_h, last_i, last_j, n, e)
        least = min(least, -d - end)
    return least, end


@numba.njit(cache=True)
def _cell(x0, y0, inv_h, last_i, last_j, x, y):
    """The spline cell (i, j) holding (x, y) — the last row/column belongs to the last cell, a point a hair
    below the origin to the first — and (t, u), the point's coordinates in it (cells of 1/inv_h m)."""
    px = (x - x0) * inv_h
    py = (y - y0) * inv_h
    i = min(max(int(px), 0), last_i)
    j = min(max(int(py), 0), last_j)
    return i, j, px - i, py - j


@numba.njit(cache=True)
def spline_value(coef, x0, y0, inv_h, last_i, last_j, x, y):
    """f of noe.terrain.spline.BicubicGrid at one point inside the grid: :func:`_spline_at`'s value alone."""
    i, j, t, u = _cell(x0, y0, inv_h, last_i, last_j, x, y)
    t2, u2 = t * t, u * u
    t3, u3 = t2 * t, u2 * u
    f = 0.0
    for a in range(4):
        q = 0.0
        for b in range(4):
            q += coef[i + a, j + b] * (_B[b, 0] + _B[b, 1] * u + _B[b, 2] * u2 + _B[b, 3] * u3)
        f += q * (_B[a, 0] + _B[a, 1] * t + _B[a, 2] * t2 + _B[a, 3] * t3)
    return f


@numba.njit(cache=True)
def _spline_values(coef, x0, y0, inv_h, last_i, last_j, n_min, n_max, e_min, e_max, n, e, out):
    """:func:`spline_value` at every (n[k], e[k]) into ``out``; False (out unfinished) if a point is off the
    grid's bounds or NaN."""
    for k in range(n.shape[0]):
        if not _inside(n_min, n_max, e_min, e_max, n[k], e[k]):
            return False
    for k in range(n.shape[0]):
        out[k] = spline_value(coef, x0, y0, inv_h, last_i, last_j, n[k], e[k])
    return True


@numba.njit(cache=True)
def _spline_at(coef, x0, y0, inv_h, last_i, last_j, x, y):
    """(f, ∂f/∂x, ∂f/∂y) of noe.terrain.spline.BicubicGrid at one point inside the grid (BicubicGrid._chunk's
    sums for one point: B_a(t) = Σ_k _B[a, k] tᵏ, f = Σ_a B_a(t) Σ_b coef[i+a, j+b] B_b(u), B′ / h for the
    gradient)."""
    i, j, t, u = _cell(x0, y0, inv_h, last_i, last_j, x, y)
    t2, u2 = t * t, u * u
    t3, u3 = t2 * t, u2 * u
    bt = np.empty(4)
    bu = np.empty(4)
    dbt = np.empty(4)
    dbu = np.empty(4)
    for a in range(4):
        bt[a] = _B[a, 0] + _B[a, 1] * t + _B[a, 2] * t2 + _B[a, 3] * t3
        bu[a] = _B[a, 0] + _B[a, 1] * u + _B[a, 2] * u2 + _B[a, 3] * u3
        dbt[a] = _DB[a, 0] + _DB[a, 1] * t + _DB[a, 2] * t2
        dbu[a] = _DB[a, 0] + _DB[a, 1] * u + _DB[a, 2] * u2
    f = 0.0
    fx = 0.0
    fy = 0.0
    for a in range(4):
        q = 0.0
        rr = 0.0
        for b in range(4):
            c = coef[i + a, j + b]
            q += c * bu[b]
            rr += c * dbu[b]
        f += q * bt[a]
        fx += q * dbt[a]
        fy += rr * bt[a]
    return f, fx * inv_h, fy * inv_h


@numba.njit(cache=True)
def _inside(n_min, n_max, e_min, e_max, n, e):
    return n >= n_min and n <= n_max and e >= e_min and e <= e_max  # NaN is outside


@numba.njit(cache=True)
def _first_crossing(coef, x0, y0, inv_h, li, lj, n_min, n_max, e_min, e_max, p0, p1, p2, b0, b1, b2, r):
    """Index k of the first r[k] with G(r[k]) ≤ 0 (−1 if none), G(r[k−1]), G(r[k]); −2 if any point of r is
    off the map (the generic path's one vectorised elevation call raises for the whole segment)."""
    for k in range(r.shape[0]):
        if not _inside(n_min, n_max, e_min, e_max, p0 + r[k] * b0, p1 + r[k] * b1):
            return -2, 0.0, 0.0
    g_prev = 0.0
    for k in range(r.shape[0]):
        h = _spline_at(coef, x0, y0, inv_h, li, lj, p0 + r[k] * b0, p1 + r[k] * b1)[0]
        g = -(p2 + r[k] * b2) - h
        if g <= 0.0:
            return k, g_prev, g
        g_prev = g
    return -1, g_prev, 0.0


@numba.njit(cache=True)
def _ray_hit_grid(coef, x0, y0, inv_h, li, lj, n_min, n_max, e_min, e_max, p0, p1, p2, b0, b1, b2, r_max, step_m):
    """:func:`_ray_hit_generic` on a bicubic grid, compiled: (status, range, dT/dn, dT/de), status _NONE,
    _HIT or _FALLBACK (Newton left the bracket or did not converge: the caller runs the generic path)."""
    nan = math.nan
    count = int(math.ceil(r_max / step_m)) + 1
    r_all = np.empty(count)
    for k in range(count):
        r_all[k] = min(k * step_m, r_max)
    near = min(count, 2 + int(math.ceil(40.0 / step_m)))
    r = r_all[:near]
    k, g_lo, g_hi = _first_crossing(coef, x0, y0, inv_h, li, lj, n_min, n_max, e_min, e_max, p0, p1, p2, b0, b1,
                                    b2, r)
    if k == -2 or k == 0:  # off the map, or the ray starts below the ground
        return _NONE, nan, nan, nan
    if k == -1 and near < count:
        r = r_all[near - 1:]
        k, g_lo, g_hi = _first_crossing(coef, x0, y0, inv_h, li, lj, n_min, n_max, e_min, e_max, p0, p1, p2, b0,
                                        b1, b2, r)
        if k == -2:
            return _NONE, nan, nan, nan
    if k < 0:
        return _NONE, nan, nan, nan
    lo, hi = r[k - 1], r[k]
    rr = lo + (hi - lo) * g_lo / (g_lo - g_hi)  # regula falsi start, then Newton inside the bracket
    for _ in range(8):
        n, e = p0 + rr * b0, p1 + rr * b1
        if not _inside(n_min, n_max, e_min, e_max, n, e):
            return _NONE, nan, nan, nan
        h, tn, te = _spline_at(coef, x0, y0, inv_h, li, lj, n, e)
        gr = -(p2 + rr * b2) - h
        slope = -b2 - (tn * b0 + te * b1)
        step = -gr / slope if slope != 0.0 else math.inf
        if abs(step) < 1e-6:
            return _HIT, rr + step, tn, te
        if not lo <= rr + step <= hi:
            break
        rr += step
    return _FALLBACK, nan, nan, nan


class RadarAltimeter(Sensor):
    """Radar altimeter: range (m) to the *real* terrain along the beam (Ainstein US-D1 / Smartmicro class).

    ``beam``: ``"body"`` (along body +z, the unit bolted to the belly) or
    ``"vertical"`` (gimballed/ slant-corrected AGL).  Range limits
    ``range_min_m`` = 0.5 m, ``range_max_m`` = 100 m (no reading outside them);
    white noise of 1σ ``sigma_floor_m`` + ``sigma_fraction`` · range =
    0.02 m + 1 % (the US-D1 user manual gives 0.5–50 m at 100 Hz and cm-level
    accuracy; 1 % of range is the usual FMCW altimeter class figure).  50 Hz,
    10 ms latency.  The terrain is the :class:`~noe.terrain.TerrainSurface` the
    flight happens over, intersected by :func:`ray_range`.
    """

    name = "radar"

    def __init__(self, terrain, rate_hz: float = 50.0, latency_s: float = 0.01, beam: str = "body",
                 range_min_m: float = 0.5, range_max_m: float = 100.0, sigma_floor_m: float = 0.02,
                 sigma_fraction: float = 0.01):
        super().__init__(rate_hz, latency_s)
        if beam not in ("body", "vertical"):
            raise ConfigError(f"radar: beam must be 'body' or 'vertical', got {beam!r}")
        self.terrain = terrain
        self.beam = beam
        self.range_min_m = _nonneg(range_min_m, "radar: range_min_m")
        self.range_max_m = positive_number(range_max_m, "radar: range_max_m")
        if not self.range_min_m < self.range_max_m:
            raise ConfigError(f"radar: range_min_m must be < range_max_m, got {range_min_m!r}, {range_max_m!r}")
        self.sigma_floor_m = positive_number(sigma_floor_m, "radar: sigma_floor_m")
        self.sigma_fraction = _nonneg(sigma_fraction, "radar: sigma_fraction")

    @property
    def sigma(self) -> np.ndarray:
        """1σ at zero range (m); the noise at range r is :meth:`sigma_at`."""
        return np.array([self.sigma_floor_m])

    def sigma_at(self, range_m: float) -> float:
        """1σ of the reading (m) at a range of ``range_m`` (m)."""
        return self.sigma_floor_m + self.sigma_fraction * range_m

    def true_range(self, truth: TruthSample) -> float:
        """The noise-free range (m) along the beam, NaN if the beam meets no terrain within the limits."""
        r = ray_range(self.terrain, truth.pos_ned, beam_direction(truth.euler, self.beam), self.range_max_m)
        return r if self.range_min_m <= r <= self.range_max_m else math.nan

    def sample(self, truth: TruthSample) -> np.ndarray | None:
        r = self.true_range(truth)
        noise = float(self.rng.standard_normal())  # drawn even without a return: the stream stays aligned
        if not math.isfinite(r):
            return None
        return np.array([r + self.sigma_at(r) * noise])


# ---------------------------------------------------------------- the suite

@dataclass(frozen=True)
class Measurement:
    """One reading: which sensor, when it was true (``t_valid``, s), when it arrived (``t_avail``, s), its value."""

    sensor: str
    t_valid: float
    t_avail: float
    value: np.ndarray


class SensorSuite:
    """Sensors sampled at their own rates from the truth the loop feeds in, returned when their latency has passed.

    ``sensors``: a sequence of :class:`Sensor` with distinct names; ``seed``:
    the one seed every sensor's random stream is spawned from (a
    ``numpy.random.SeedSequence`` child per sensor, in the order given).
    ``g``: gravity of the truth (m/s²) for the specific force.
    """

    def __init__(self, sensors, seed: int = 0, g: float = G_MPS2):
        self.sensors = list(sensors)
        names = [s.name for s in self.sensors]
        if len(set(names)) != len(names):
            raise ConfigError(f"SensorSuite: sensor names must be distinct, got {names}")
        self.by_name = dict(zip(names, self.sensors))
        self.seed = seed
        self.g = finite_number(g, "SensorSuite: g")
        self._t_prev: float | None = None

    @classmethod
    def default(cls, terrain, seed: int = 0, *, gnss_outages=(), radar_beam: str = "body") -> SensorSuite:
        """GNSS, IMU, magnetometer, barometer and radar altimeter with their default figures."""
        return cls([Imu(), Gnss(outages=gnss_outages), Magnetometer(), Barometer(),
                    RadarAltimeter(terrain, beam=radar_beam)], seed)

    def __getitem__(self, name: str) -> Sensor:
        try:
            return self.by_name[name]
        except KeyError:
            raise ConfigError(f"SensorSuite: no sensor {name!r}; have {sorted(self.by_name)}") from None

    def reset(self, t0: float, x0_true) -> list[Measurement]:
        """Start at t0 (s) with the truth x0 (12,): fresh random streams and biases; returns what is available at t0."""
        children = np.random.SeedSequence(self.seed).spawn(len(self.sensors))
        for sensor, child in zip(self.sensors, children):
            sensor.reset(np.random.default_rng(child))
        self.t0 = float(t0)
        self._next = {s.name: (0 if s.first_sample_at_start else 1) for s in self.sensors}
        self._pending: list[Measurement] = []
        self._t_prev, self._x_prev = self.t0, np.array(x0_true, dtype=float)
        truth0 = truth_at_rest(self.t0, self._x_prev, self.g)
        for sensor in self.sensors:
            if self._next[sensor.name] == 0:
                self._take(sensor, truth0)
                self._next[sensor.name] = 1
        return self._release(self.t0)

    def _take(self, sensor: Sensor, truth: TruthSample) -> None:
        value = sensor.sample(truth)
        if value is not None:
            self._pending.append(Measurement(sensor.name, truth.t, truth.t + sensor.latency_s, value))

    def _release(self, t: float) -> list[Measurement]:
        ready = [m for m in self._pending if m.t_avail <= t + TIME_EPS_S]
        self._pending = [m for m in self._pending if m.t_avail > t + TIME_EPS_S]
        ready.sort(key=lambda m: (m.t_valid, m.sensor))
        return ready

    def measure(self, t: float, x_true) -> list[Measurement]:
        """Advance to t (s) with the truth x_true (12,) there; the readings that became available in (t_prev, t].

        Sorted by validity time.  Samples are taken at ``t0 + i / rate_hz`` in
        (t_prev, t] from the truth interpolated between the previous call's state and this one.
        """
        if self._t_prev is None:
            raise ConfigError("SensorSuite.measure: call reset(t0, x0) first")
        t = float(t)
        if not t > self._t_prev:
            raise ConfigError(f"SensorSuite.measure: time must advance, got t = {t} after {self._t_prev}")
        x = np.array(x_true, dtype=float)
        truth = TruthInterpolator(self._t_prev, self._x_prev, t, x, self.g)
        for sensor in self.sensors:
            i = self._next[sensor.name]
            while True:
                ts = self.t0 + i / sensor.rate_hz
                if ts > t + TIME_EPS_S:
                    break
                ts = min(ts, t)
                self._take(sensor, truth(ts))
                i += 1
            self._next[sensor.name] = i
        self._t_prev, self._x_prev = t, x
        return self._release(t)

"""Navigation: what the closed loop reads instead of the true state (docs/navigation.md).

:class:`Navigation` owns a :class:`~noe.world.sensors.SensorSuite` and an
:class:`~noe.world.estimator.ErrorStateKF`.  The loop calls ``reset(t0, x0_true)``
once and ``step(t, x_true, u_applied)`` once per control period; the sensors
run at their own rates inside and ``step`` returns the estimated 12-state
``x_hat`` the MPC reads.  ``perfect`` navigation returns ``x_true`` itself (a
copy, bit for bit), so a calm world flies as before this module existed.

Presets (:data:`PRESETS`, by the world's turbulence level): ``calm`` is perfect
navigation; ``light``, ``moderate``, ``severe`` are the default sensors and the
filter with the wind allowed to wander faster (``wind_walk`` 0.05, 0.2, 0.5 m/s/√s), the aerodynamic
model's error of that turbulence and the slow aerodynamic offset of a vehicle that is not the model
(:data:`AERO_OFFSET`).
"""

from __future__ import annotations

import math

import numpy as np

from noe.errors import ConfigError
from noe.vehicle import HelicopterParams, State
from noe.vehicle.trim import body_to_ned
from noe.world.estimator import (
    EP,
    ETH,
    EV,
    NBA,
    NBB,
    NBG,
    NO,
    NQ,
    NW,
    SENSORS,
    ErrorStateKF,
    FilterConfig,
    _estimation_errors,
    nominal_from_state,
    quat_exp,
    quat_mul,
    state_from_nominal,
)
from noe.world.sensors import Measurement, SensorSuite, elevation_or_nan

AERO_OFFSET = {"p0_aero_offset_mps2": 0.3, "aero_offset_walk": 0.02}
"""The aerodynamic model's slow offset in the presets' truth vehicle (not the model: drawn ±10 %, blow-back, CG
offset, lags): 1σ 0.3 m/s² — the disc's blow-back at 10 m/s of airspeed, k_μ·10·g = 3.09e-3·10·9.81, which the
model's force from the commanded cyclic does not have; a CG offset of 0.01 m adds g·c_x/h_R ≈ 0.2 — and a walk
of 0.02 m/s²/√s (the blow-back changes with the airspeed)."""

AERO_COMMAND = {"aero_command_window_s": 0.2}
"""The presets' truth actuators (lag 0.07 s, rate limits, one 0.05 s period of delay) follow a command step in
≈ 0.1–0.2 s, while the aerodynamic update's model force F_xy(u) follows it at once: the update's NIS peaked at
365 (median 257, dimension 2) 0.15 s after each MPC update, and over the world study's flights the update had a
mean NIS of 5.3 with 25 % (moderate, 5 m/s wind) to 58 % (severe, calm air) of its readings rejected by the gate.
With the force change over the last 0.2 s added to its variance (FilterConfig.aero_command_window_s), one 120 s
flight per preset (Mt. Adams, 10 kts, seed 1): mean NIS 0.76 / 1.49 / 1.82 (light / moderate / severe, calm
air), 1.21 / 1.28 (moderate / severe, 5 m/s wind), 0–1.8 % rejected; 0.15 s gave 1.11 / 2.26 / 2.82 with
2.8–6 % rejected, 0.25 s 0.69 / 1.37 / 1.68."""

PRESETS: dict[str, dict | None] = {
    "calm": None,
    "light": {"wind_walk": 0.05, "aero_model_mps2": 0.07, **AERO_OFFSET, **AERO_COMMAND},
    "moderate": {"wind_walk": 0.2, "aero_model_mps2": 0.10, **AERO_OFFSET, **AERO_COMMAND},
    "severe": {"wind_walk": 0.5, "aero_model_mps2": 0.14, **AERO_OFFSET, **AERO_COMMAND},
}
"""Preset name → None (perfect navigation) or the :class:`FilterConfig` overrides over the sensors' figures.
``aero_model_mps2``, the aerodynamic model's fast error: the model-plant figure 0.05 m/s² and, in quadrature, the
blow-back of the turbulence, k_μ·g·σ_u at 6 m AGL (σ_u = 1.49 / 2.98 / 4.47 m/s: 0.045 / 0.090 / 0.136 m/s²)."""

ALIGN_S = 30.0
"""Alignment before t0 (s): the flight begins in the air with its navigation running, as a real one does — the
sensors and the filter run for this long over the vehicle flying its start state's steady straight flight up to
the start (position p0 + v(t − t0), attitude and body velocity those of the start, rates zero), and the flight's
first estimate is that filter's.  30 s is 6 times the slowest error mode's decorrelation (the tilt /
accelerometer-bias pair, ≈ 5 s: world study, NEES lag correlation) and 300 GNSS fixes.  0: a cold start, the
filter at t0 from the truth plus an error drawn from its initial covariance (1 m per position axis), which the
first update acts on before any measurement has been fused (world study: up to 1.6 m of AGL error on the
Mt. Adams slope at t = 0)."""

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "n", "e", "d")
ERROR_NAMES = ("n", "e", "d", "vn", "ve", "vd", "roll", "pitch", "yaw")
"""The 9 error components logged: position (m, NED), velocity (m/s, NED), attitude error δθ (rad, body axes)."""

LOG_COLUMNS = (
    ["t"] + [f"est_{s}" for s in STATE_NAMES] + [f"err_{s}" for s in ERROR_NAMES]
    + [f"sd_{s}" for s in ERROR_NAMES] + ["agl_true", "agl_est", "wind_n", "wind_e", "baro_bias"]
    + [f"gyro_bias_{a}" for a in "xyz"] + [f"accel_bias_{a}" for a in "xyz"] + ["aero_offset_x", "aero_offset_y"]
    + ["nees", "gnss_avail"]
    + [f"nis_{s}" for s in SENSORS]
)
"""Columns of :meth:`Navigation.log`, one row per ``step`` (SI units; errors are estimate − truth;
``sd_*`` the filter's 1σ; ``nees`` the normalised estimation error squared of the 9 errors; ``nis_*``
the last normalised innovation squared of each update in the step, NaN if none; ``gnss_avail`` 1 when
a GNSS fix arrived in the step).  In perfect mode the errors are 0 and the filter columns NaN."""


class Navigation:
    """Sensors + filter between the truth and the controller (module docstring).

    ``terrain``: the surface flown over (the radar's truth and the filter's map);
    ``dt``: the loop's control period (s); ``sensors``: a :class:`SensorSuite`
    (default: :meth:`SensorSuite.default` with ``seed``); ``config``: the filter's
    :class:`FilterConfig` (default: the sensors' figures); ``params``: the
    vehicle model's; ``perfect``: return the truth; ``seed``: the sensors' seed
    (when ``sensors`` is not given) and the initial estimate error's;
    ``initial_error``: start the filter from the truth plus an error drawn from
    its initial covariance (default), or from the truth itself; ``align_s``: the
    alignment flown before t0 (:data:`ALIGN_S`; 0: a cold start at t0).
    """

    def __init__(self, terrain, dt: float, *, sensors: SensorSuite | None = None, config: FilterConfig | None = None,
                 params: HelicopterParams | None = None, perfect: bool = False, seed: int = 0,
                 initial_error: bool = True, align_s: float = ALIGN_S):
        self.terrain = terrain
        self.dt = float(dt)
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ConfigError(f"Navigation: dt must be a positive number of s, got {dt!r}")
        self.perfect = bool(perfect)
        self.seed = int(seed)
        self.params = params or HelicopterParams()
        self.initial_error = bool(initial_error)
        self.align_s = float(align_s)
        if not (math.isfinite(self.align_s) and self.align_s >= 0.0):
            raise ConfigError(f"Navigation: align_s must be a number of s >= 0, got {align_s!r}")
        self.sensors = sensors
        self.filter = None
        if not self.perfect:
            self.sensors = sensors or SensorSuite.default(terrain, self.seed)
            if "imu" not in self.sensors.by_name:
                raise ConfigError("Navigation: the sensor suite needs an 'imu' (the filter propagates with it)")
            self.config = config or FilterConfig.from_sensors(self.sensors)
            imu = self.sensors["imu"]
            latency = max(s.latency_s for s in self.sensors.sensors)
            horizon = math.ceil(latency * imu.rate_hz - 1e-9) / imu.rate_hz
            self.filter = ErrorStateKF(self.config, terrain, self.params, imu.rate_hz, horizon)
        self._rows: list[np.ndarray] = []

    @classmethod
    def from_preset(cls, preset: str, seed: int, terrain, dt: float, *, params: HelicopterParams | None = None,
                    gnss_outages=(), initial_error: bool = True, align_s: float = ALIGN_S) -> Navigation:
        """Navigation for the world preset ``preset`` (:data:`PRESETS`) with the sensors' noise seeded by ``seed``.

        ``gnss_outages``: GNSS outage intervals [(t0, t1), …] (s), ignored in perfect mode; ``align_s`` as the
        constructor's.
        """
        if preset not in PRESETS:
            raise ConfigError(f"navigation preset must be one of {sorted(PRESETS)}, got {preset!r}")
        overrides = PRESETS[preset]
        if overrides is None:
            return cls(terrain, dt, params=params, perfect=True, seed=seed)
        sensors = SensorSuite.default(terrain, seed, gnss_outages=gnss_outages)
        return cls(terrain, dt, sensors=sensors, config=FilterConfig.from_sensors(sensors, **overrides),
                   params=params, seed=seed, initial_error=initial_error, align_s=align_s)

    # -- the loop's calls -------------------------------------------------------------------
    def reset(self, t0: float, x0_true) -> None:
        """Start at t0 (s) over the true state x0_true (12,), after the alignment (:data:`ALIGN_S`) flown up to
        it; forgets the log (the alignment leaves no rows)."""
        x0 = np.array(x0_true, dtype=float)
        if x0.shape != (12,):
            raise ConfigError(f"Navigation.reset: x0_true must have shape (12,), got {x0.shape}")
        self._rows = []
        self.t = float(t0)
        self._last_rates = x0[State.P:State.R + 1].copy()
        if self.perfect:
            self._x_hat = x0.copy()
            return
        n_align = int(round(self.align_s / self.dt))
        t_start = float(t0) - n_align * self.dt
        v_ned = body_to_ned(x0[State.PHI], x0[State.THETA], x0[State.PSI]) @ x0[State.U:State.W + 1]
        steady = x0.copy()
        steady[State.P:State.R + 1] = 0.0

        def flown(t):  # the start's steady straight flight at time t ≤ t0
            x = steady.copy()
            x[State.N:State.D + 1] = x0[State.N:State.D + 1] + v_ned * (t - float(t0))
            return x

        x_start = flown(t_start) if n_align else x0
        xn = nominal_from_state(x_start)
        if self.initial_error:
            rng = np.random.default_rng([self.seed, 0x6E6176])  # the initial error's own stream
            e = self.config.p0_sigma[:9] * rng.standard_normal(9)
            xn[EP] -= e[EP]
            xn[EV] -= e[EV]
            xn[NQ] = quat_mul(xn[NQ], quat_exp(-e[ETH]))
        self.filter.reset(t_start, xn)
        for m in self.sensors.reset(t_start, x_start):
            self._push(m)
        self._x_hat = state_from_nominal(xn, self._last_rates)
        for i in range(1, n_align + 1):
            t = t0 if i == n_align else t_start + i * self.dt
            self._estimate(t, flown(t) if i < n_align else x0, None)
        self.t = float(t0)

    @property
    def x_hat(self) -> np.ndarray:
        """The latest estimate (12,), a copy: after ``reset`` the initial one (the truth in perfect mode)."""
        return self._x_hat.copy()

    def _push(self, m: Measurement) -> None:
        if m.sensor == "imu":
            self.filter.push_imu(m.t_valid, m.value)
        else:
            self.filter.push(m)

    def step(self, t: float, x_true, u_applied=None) -> np.ndarray:
        """The estimate x_hat (12,) at t (s) given the truth x_true (12,) there.

        ``u_applied``: the control (4,) held over the period that ended at t (the one
        applied at the previous step), or None (no aerodynamic update this step).
        """
        if self.perfect:
            x_hat = np.array(x_true, dtype=float)
            self._rows.append(self._perfect_row(t, x_hat))
            self._x_hat = x_hat
            return x_hat.copy()
        x = np.array(x_true, dtype=float)
        x_hat, xn, P, gnss_avail = self._estimate(t, x, u_applied)
        self._rows.append(self._row(t, x, x_hat, xn, P, gnss_avail))
        return x_hat.copy()

    def _estimate(self, t: float, x: np.ndarray, u_applied):
        """Advance the sensors and the filter to t over the truth x: (x_hat, nominal, P, a GNSS fix arrived)."""
        ms = self.sensors.measure(t, x)
        imu = [m for m in ms if m.sensor == "imu"]
        gnss_avail = any(m.sensor == "gnss" for m in ms)
        for m in ms:
            self._push(m)
        if imu and u_applied is not None:
            u = np.asarray(u_applied, dtype=float)
            if u.shape != (4,):
                raise ConfigError(f"Navigation.step: u_applied must have shape (4,), got {u.shape}")
            f_mean = np.mean([m.value[3:5] for m in imu], axis=0)
            t_mid = float(np.mean([m.t_valid for m in imu])) - 0.5 / self.sensors["imu"].rate_hz
            self.filter.push(Measurement("aero", t_mid, t, np.concatenate([f_mean, [len(imu)], u])))
        xn, P = self.filter.advance(t)
        if imu:  # the body rates at t: the latest gyro sample (the period's mean would be half a period old)
            self._last_rates = max(imu, key=lambda m: m.t_valid).value[:3].copy()
        x_hat = state_from_nominal(xn, self._last_rates - xn[NBG])
        self.t = float(t)
        self._x_hat = x_hat
        return x_hat, xn, P, gnss_avail

    # -- the log ------------------------------------------------------------------------------
    def _agl(self, x) -> float:
        return float(-x[State.D] - elevation_or_nan(self.terrain, x[State.N], x[State.E]))

    def _perfect_row(self, t, x) -> np.ndarray:
        row = np.full(len(LOG_COLUMNS), np.nan)
        row[0] = t
        row[1:13] = x
        row[13:22] = 0.0
        agl = self._agl(x)
        row[31:33] = agl
        return row

    def _row(self, t, x, x_hat, xn, P, gnss_avail) -> np.ndarray:
        # estimate − truth (position, NED velocity, −δθ with truth = est ⊗ Exp(δθ)), its NEES and 1σ (compiled)
        err, nees, sd = _estimation_errors(x, x_hat, xn, P)
        nis = [self.filter.step_nis.get(s, math.nan) for s in SENSORS]
        return np.concatenate([[t], x_hat, err, sd, [self._agl(x), self._agl(x_hat)],
                               xn[NW], [xn[NBB]], xn[NBG], xn[NBA], xn[NO], [nees, float(gnss_avail)], nis])

    def log(self) -> dict[str, np.ndarray]:
        """The per-step columns :data:`LOG_COLUMNS` as arrays (one row per ``step``)."""
        A = np.array(self._rows) if self._rows else np.zeros((0, len(LOG_COLUMNS)))
        return {c: A[:, i].copy() for i, c in enumerate(LOG_COLUMNS)}

    def summary(self) -> dict:
        """Estimation RMS (:func:`estimation_rms`) and, unless perfect, the updates' counts and mean NIS."""
        out = {"mode": "perfect" if self.perfect else "estimated", **estimation_rms(self.log())}
        if not self.perfect:
            out["updates"] = {s: {"accepted": st["accepted"], "rejected": st["rejected"], "forced": st["forced"],
                                  "mean_nis": st["nis_sum"] / st["accepted"] if st["accepted"] else math.nan}
                              for s, st in self.filter.stats.items()}
            out["late_measurements"] = self.filter.late
            out["radar_unpredicted"] = self.filter.unpredicted
        return out


def estimation_rms(log: dict[str, np.ndarray], t_from: float = -math.inf) -> dict[str, float]:
    """RMS over the log's rows with t ≥ ``t_from`` (s) of the estimation errors, for a flight's summary.

    Keys: ``position_m`` (3-D), ``horizontal_m``, ``vertical_m``, ``velocity_mps`` (3-D),
    ``attitude_rad`` (‖δθ‖), ``roll_pitch_rad`` (‖(δθ_x, δθ_y)‖), ``yaw_rad``, ``agl_m``
    (estimated − true height above the terrain), ``mean_nees`` (of 9 dof; NaN in perfect mode).
    """
    keep = log["t"] >= t_from

    def rms(*cols):
        sq = sum(log[c][keep] ** 2 for c in cols)
        return float(np.sqrt(np.mean(sq))) if sq.size else math.nan

    agl = log["agl_est"][keep] - log["agl_true"][keep]
    nees = log["nees"][keep]
    return {
        "position_m": rms("err_n", "err_e", "err_d"),
        "horizontal_m": rms("err_n", "err_e"),
        "vertical_m": rms("err_d"),
        "velocity_mps": rms("err_vn", "err_ve", "err_vd"),
        "attitude_rad": rms("err_roll", "err_pitch", "err_yaw"),
        "roll_pitch_rad": rms("err_roll", "err_pitch"),
        "yaw_rad": rms("err_yaw"),
        "agl_m": float(np.sqrt(np.mean(agl ** 2))) if agl.size else math.nan,
        "mean_nees": float(np.mean(nees)) if nees.size and np.all(np.isfinite(nees)) else math.nan,
    }


__all__ = ["Navigation", "PRESETS", "LOG_COLUMNS", "estimation_rms"]

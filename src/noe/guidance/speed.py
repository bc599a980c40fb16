"""Speed adaptation: slow down ahead of a climb or descent the vehicle cannot follow at speed, and
restore the nominal speed after (issue 11 item 5; thesis Table 5-4 shows why: the faster, the gentler
the slope that can be entered).

The references of :mod:`noe.guidance.reference` advance at the nominal speed V; the altitude
reference is terrain + AGL, raised over wires by :mod:`noe.obstacles.avoidance`.  Following it at
speed v asks for a vertical speed v·h'(s) (h'(s) the slope of the altitude reference along the path
s).  The closed loop follows a change of vertical speed with an error of about
Δw·τ (τ ≈ 0.45 s, measured: the level-entry ramp envelope of the sections study, where the entry
error reaches the 6 m AGL at Δw ≈ 13 m/s), so it is held below a climb rate ``climb_mps`` and a
descent rate ``descent_mps``:

    v_lim(s) = min(V, w_c / h'⁺(s), w_d / h'⁻(s))

A speed profile v(s) ≤ v_lim(s) is then made reachable: a backward pass limits the deceleration to
``decel_mps2`` (v(s) ≤ √(v(s')² + 2 a_d (s' − s)), so the slowdown starts ahead of time) and a
forward pass from the speed commanded now keeps every change within ``accel_mps2`` (the restore)
and ``decel_mps2``: a limit seen too late to be met is exceeded rather than met by a step in speed
(a vehicle started at 45 kts on a 40° slope, asked to drop to 8 m/s at once, pitched up and hit the
slope within 0.6 s; Rainier line 3 of the robustness grid).
The reference is re-timed along its own path: sample k is where the profile is k·dt seconds from
now; positions, heading and the AGL offset (the wire raise) are interpolated along the path and
the terrain is evaluated at the new points.

The speed commanded now is the adaptation's own state (the previous profile at this time), not the
vehicle's measured speed, so a vehicle that lags the reference does not drag it down.  The profile
the reference is re-timed to, though, starts from the vehicle's own speed v_x along the path when the
loop gives it (``vehicle_mps``): it is capped at what a restore from there reaches,

    v_ref(s) = min(v(s), √(v_x² + 2 a_a s))        (a_a = ``accel_mps2``)

so a vehicle that has fallen behind (slowed by a climb, a wire, a headwind gust) is asked to speed up
no harder than a restore, not to catch a reference that runs off at the commanded speed: flight 47 of
the reliability campaign, at 5 m/s under a reference moving at 17 m/s (12 m ahead after 1 s), pitched
36° nose down, its tilt backtracking kept 1/16 of every QP step and it sank into the slope.  The
commanded state still follows the uncapped profile: the vehicle lags, the target does not.  A vehicle
at or above the profile's speed meets no cap.  When no limit binds and the commanded speed is
nominal, the reference is returned unchanged (bit for bit: flights that never slow down are today's
flights).  Only the terrain map ahead within the horizon
(V·T_P, 230 m at 45 kts over 10 s) is looked at, which covers the deceleration from 45 kts to
20 kts at 1.5 m/s² (≈ 130 m).

**Speed vs sight** (issue 13 item 4; optional, ``sight``: a :class:`SightLimit`).  Beyond what the
LIDAR has seen the altitude reference rests on the map, which may be ``climb_margin_m`` too low
(k·σ of the map product).  The vehicle must be able to climb that margin within the distance d it
has seen along its path: a climb of Δh at the climb rate w_c after the closed loop's response time τ
takes Δh/w_c + τ, so

    v_sight = d / (Δh / w_c + τ)

caps the profile at every sample (d is measured from the vehicle now: the sight ahead of a later
sample is longer, so the cap is conservative there), then the same deceleration / restore passes
make it reachable.  d is the arc length along the reference path to its first sample over terrain
not yet seen (:meth:`SightLimit.seen_distance_m`; the path's whole length when all of it is seen).
Without ``sight`` nothing changes.  Stopping (v ≤ √(2 a d)) is not the criterion: the vehicle is
not asked to hover, it climbs away.

**Seen trend** (with ``sight``).  Past the seen distance the fused map is the prior plus the innovations
spread from the seen nodes, which can over-correct: on São Tomé route A (map 30–90 m above the truth) the
reference 20–40 m ahead lay 30–58 m below the truth and asked for a 36 m dive within the horizon, which the
MPC flew until the real slope came into view.  So the altitude reference past the first unseen sample is
held at least on the line the last :data:`TREND_M` of seen path sets (:meth:`SightLimit.hold_seen_trend`),
capped at ``climb_margin_m`` above the map (so a steep seen climb before a crest is not carried on without
bound): the unseen map may raise it, never pull it below the seen trend.  The speed profile's climb limit
sees the held reference.

**Arrival** (``not_before``: (sample, T) pairs; the obstacle guidance's wire zones, whose raised
reference needs T to climb to its target, noe.obstacles.avoidance "Arrival (wires)").  The samples
up to each such sample are capped at the largest speed c with which a profile from the speed
commanded now — slowing at ``decel_mps2`` (or speeding up at ``accel_mps2``) to c, then holding c —
takes at least T to get there (:meth:`SpeedAdaptation.arrival_cap_mps`, a bisection on that closed
form); the passes above then make the capped profile reachable, which only arrives later.  When the
nominal speed already takes T, nothing changes; when even ``min_speed_mps`` arrives too soon the cap
is that floor.

**Entry** (:meth:`SpeedAdaptation.entry_speed_mps`; the closed loop's start when a flight has the
adaptation).  A flight enters at the speed the profile would have brought it in at along its path: the
climb and descent limits of the reference drawn from the start, made reachable by the backward pass (no
sight cap: nothing has been scanned yet), and the commanded speed starts there.  Entering at the nominal
speed instead put the vehicle at a vertical speed its own limits forbid from t = 0: 45 kts level onto a
40° slope asks for a 19 m/s step in climb rate (the entry error reaches 6 m at 13 m/s; the test flies it
into the slope), and trimmed on the path it was beyond the truth vehicle's envelope (on-path campaign
flight 896: no steady flight at 25.8 m/s on that climb; it reaches now).  Where the limits do not bind at
the start the entry is the nominal speed, bit for bit.  The limits are the model vehicle's: behind a
rate-limited rotor a level entry loses more.  So with an :class:`EntryActuator` (the world presets' rotor,
``noe.mission``) a level entry is also no faster than the largest speed whose entry loss — the least max AGL
error any thrust history reaches through that actuator, climbing and sinking
(:func:`noe.world.truth.entry_bound_m`, over the planning map) — is ``loss_max_m`` (half the AGL); a bisection
on the speed.  Reliability campaign, level entries: 13 of 18 collisions had a loss of 6.1–11.2 m at their
nominal speed, beyond the 6 m AGL for any controller (docs/campaigns.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numba
import numpy as np

from noe.errors import ConfigError
from noe.guidance.reference import ReferenceHorizon


@dataclass(frozen=True)
class SpeedLimits:
    """Settings of the speed adaptation (SI units)."""

    climb_mps: float = 10.0  # vertical speed asked of the closed loop, up (m/s)
    descent_mps: float = 8.0  # ... and down (m/s)
    decel_mps2: float = 1.5  # deceleration of the speed profile ahead of a limit (m/s²)
    accel_mps2: float = 1.0  # acceleration back to the nominal speed (m/s²)
    min_speed_mps: float = 3.0  # never slower than this (m/s)

    def __post_init__(self):
        for name in ("climb_mps", "descent_mps", "decel_mps2", "accel_mps2", "min_speed_mps"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"speed adaptation {name} must be a positive number, got {v!r}")


@dataclass(frozen=True)
class EntryActuator:
    """The main-rotor thrust's response a level entry must climb (or sink) through (module docstring,
    "Entry"): from ``thrust0`` (m/s², the level trim) toward ``thrust_max`` or 0 through a first-order lag
    ``tau_s`` (s), a rate limit ``rate`` (m/s³) and a transport delay ``delay_s`` (s) — the vehicle's nominal
    rotor figures (:func:`noe.world.truth.preset_actuators`), not a drawn truth vehicle's; ``loss_max_m``: the
    least AGL loss (m) an ideal controller would still see that the entry may ask for."""

    thrust0: float
    thrust_max: float
    tau_s: float
    rate: float
    delay_s: float
    loss_max_m: float

    @classmethod
    def preset(cls, speed_mps: float, heading_rad: float, agl_m: float, dt: float = 0.05) -> EntryActuator:
        """The world presets' nominal thrust actuator (noe.world.truth.preset_actuators at control period ``dt``)
        from the model vehicle's level trim at ``speed_mps`` along ``heading_rad``, to the model's most thrust;
        the loss held to half of ``agl_m``."""
        from noe.vehicle import Control, HelicopterParams, trim_forward
        from noe.world.truth import preset_actuators

        params = HelicopterParams()
        act = preset_actuators(dt)
        _, u_trim = trim_forward(speed_mps, heading_rad, params)
        return cls(thrust0=float(u_trim[Control.T_MR]), thrust_max=params.thrust_max_g * params.g,
                   tau_s=act["actuator_tau_s"][Control.T_MR], rate=act["rate_limit"][Control.T_MR],
                   delay_s=act["delay_s"], loss_max_m=0.5 * agl_m)

    def bound(self, terrain, start_ne, heading_rad: float, speed_mps: float, climb: bool,
              **options) -> tuple[float, float]:
        """:func:`noe.world.truth.entry_bound_m` through this actuator: (least max AGL error (m), its time (s)) of
        a level entry at ``speed_mps`` (m/s) climbing (thrust to ``thrust_max``) or sinking (thrust cut)."""
        from noe.world.truth import entry_bound_m

        return entry_bound_m(terrain, start_ne, heading_rad, speed_mps, self.thrust0, tau_s=self.tau_s,
                             rate=self.rate, delay_s=self.delay_s,
                             climb_to=self.thrust_max if climb else None, **options)

    def loss_m(self, terrain, start_ne, heading_rad: float, speed_mps: float) -> float:
        """The least max AGL error (m) any controller has entering level at ``speed_mps`` (m/s) over ``terrain``
        (:func:`noe.world.truth.entry_bound_m`, climbing and sinking; 2 s at 10 ms steps, exact for the actuator)."""
        return max(self.bound(terrain, start_ne, heading_rad, speed_mps, climb, seconds=2.0, h=0.01)[0]
                   for climb in (True, False))


PUSH_MPS2 = None
"""Largest downward vertical acceleration the sight-limited reference asks for (m/s²; :meth:`SightLimit.envelope`)."""
PULL_MPS2 = 1.5
"""Largest upward vertical acceleration the sight-limited reference asks for (m/s²)."""


TREND_M = 20.0
"""Length of seen path (m) whose slope :meth:`SightLimit.hold_seen_trend` carries on past the seen distance."""


@numba.njit(cache=True)
def _upper_hull(t, g, hull) -> int:
    """Upper concave hull of the points (t_k, g_k), t increasing (Andrew's monotone chain): its vertex indices
    into ``hull[:count]``, returns count."""
    m = 0
    for k in range(len(g)):
        while m >= 2:
            i, j = hull[m - 2], hull[m - 1]
            if (g[j] - g[i]) * (t[k] - t[i]) <= (g[k] - g[i]) * (t[j] - t[i]):
                m -= 1  # j lies on or below the chord i–k
            else:
                break
        hull[m] = k
        m += 1
    return m


class SightLimit:
    """The sight cap of the speed profile (module docstring): v ≤ d_seen / (Δh / w_c + τ).

    ``seen``: a callable (n, e) → bool array, True over terrain the sensor has
    seen (e.g. a fused map's cells seen at all four corners, :meth:`from_fused`); ``climb_margin_m``:
    Δh, how much too low the unseen map may be (m); ``response_s``: τ (s);
    ``near_m``: unseen samples this close to the vehicle (m along the path) before the first seen one do
    not end the seen distance — the quantisation of a cell mask (:meth:`from_fused`: a node's
    diagonal), whose cell under the vehicle may have corners behind it, unscanned at the start of a flight.
    """

    def __init__(self, seen, climb_margin_m: float, response_s: float = 0.45,
                 push_mps2: float | None = PUSH_MPS2, pull_mps2: float | None = PULL_MPS2, near_m: float = 0.0):
        for name, v in (("climb_margin_m", climb_margin_m), ("response_s", response_s), ("near_m", near_m)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"sight limit {name} must be a number >= 0, got {v!r}")
        for name, v in (("push_mps2", push_mps2), ("pull_mps2", pull_mps2)):
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"sight limit {name} must be a positive number or None, got {v!r}")
        self.seen = seen
        self.climb_margin_m = float(climb_margin_m)
        self.response_s = float(response_s)
        self.push_mps2 = None if push_mps2 is None else float(push_mps2)
        self.pull_mps2 = None if pull_mps2 is None else float(pull_mps2)
        self.near_m = float(near_m)

    def envelope(self, h: np.ndarray, dt: float) -> np.ndarray:
        """The altitude reference raised to the lowest profile above it whose vertical acceleration stays
        within −push_mps2 … +pull_mps2 (samples ``dt`` s apart; unchanged when both are None).

        Push-over: the dilation D_k = max_j h_j − ½ a_p ((k − j) dt)² (a max of parabolas of curvature
        −a_p: D'' ≥ −a_p, D ≥ h).  Pull-up: the smallest H ≥ D with H'' ≤ a_u, i.e. H − ½ a_u t² the
        upper concave hull of D − ½ a_u t² (monotone chain); where H leaves D it is a parabola of
        curvature a_u, so −a_p ≤ H'' ≤ a_u and H ≥ D ≥ h."""
        h = np.asarray(h, dtype=float)
        if len(h) < 3 or (self.push_mps2 is None and self.pull_mps2 is None):
            return h
        t = np.arange(len(h)) * dt
        out = h
        if self.push_mps2 is not None:
            lag = t[:, None] - t[None, :]
            out = np.max(h[None, :] - 0.5 * self.push_mps2 * lag * lag, axis=1)
        if self.pull_mps2 is not None:
            g = out - 0.5 * self.pull_mps2 * t * t
            hull = np.empty(len(g), dtype=np.int64)
            hull = hull[: _upper_hull(t, g, hull)]
            out = np.interp(t, t[hull], g[hull]) + 0.5 * self.pull_mps2 * t * t
            out = np.maximum(out, h)  # rounding only: the hull is ≥ g
        return out

    @classmethod
    def from_fused(cls, fused, climb_margin_m: float, response_s: float = 0.45) -> SightLimit:
        """Seen = :meth:`FusedElevationMap.seen_at` (all four nodes of the point's cell have fused a return);
        ``near_m`` is a node's diagonal (the farthest a path sample can be from a corner of its cell)."""
        return cls(fused.seen_at, climb_margin_m, response_s, near_m=fused.grid.spacing_m * math.sqrt(2.0))

    def first_unseen(self, s: np.ndarray, n: np.ndarray, e: np.ndarray) -> int:
        """Index of the first path sample over unseen terrain (``len(s)`` if none; arc length s, m).

        Unseen samples within ``near_m`` of the vehicle that come before the first seen sample are passed
        over: at t = 0 the cell under the vehicle may have corners behind it that no scan has reached (the
        LIDAR looks ahead), which read as d = 0 and slowed every LIDAR flight at its first update."""
        seen = np.asarray(self.seen(n, e), dtype=bool)
        lead = (s < self.near_m) & ~np.logical_or.accumulate(seen)  # unseen, near, before anything seen
        unseen = ~(seen | lead)
        return int(np.argmax(unseen)) if unseen.any() else len(s)

    def seen_distance_m(self, s: np.ndarray, n: np.ndarray, e: np.ndarray) -> float:
        """Arc length (m) to the first path sample over unseen terrain (the path's length if none;
        :meth:`first_unseen`)."""
        first = self.first_unseen(s, n, e)
        return float(s[first]) if first < len(s) else float(s[-1])

    def hold_seen_trend(self, s: np.ndarray, n: np.ndarray, e: np.ndarray, h: np.ndarray) -> np.ndarray:
        """The altitude reference h (m) at path samples (arc length s, m; position n, e) held, past the first
        sample over unseen terrain, at least on the line the last :data:`TREND_M` of seen path sets — but
        never more than ``climb_margin_m`` above h, the most the sight limit allows the map to be too low: the
        map ahead is trusted to rise above the seen trend, not to fall below it (module docstring, "Seen
        trend").  Unchanged when the whole path is seen or less than two samples of it are."""
        h = np.asarray(h, dtype=float)
        first = self.first_unseen(s, n, e)
        if first >= len(s) or first < 2:
            return h
        last = first - 1
        back = int(np.searchsorted(s, s[last] - TREND_M))
        if s[last] - s[back] < 1e-6:
            return h
        slope = (h[last] - h[back]) / (s[last] - s[back])
        out = h.copy()
        trend = np.minimum(h[last] + slope * (s[first:] - s[last]), h[first:] + self.climb_margin_m)
        out[first:] = np.maximum(h[first:], trend)
        return out

    def speed_cap_mps(self, seen_m: float, climb_mps: float) -> float:
        """v_sight (m/s) for a seen distance (m) and climb rate (m/s); inf when no margin is needed."""
        time_s = self.climb_margin_m / climb_mps + self.response_s
        return math.inf if time_s <= 0 else seen_m / time_s


class SpeedAdaptation:
    """Re-times the reference horizon to a speed profile the vehicle can follow (module docstring)."""

    def __init__(self, terrain, nominal_mps: float, limits: SpeedLimits | None = None,
                 sight: SightLimit | None = None, entry_actuator: EntryActuator | None = None):
        if not (nominal_mps > 0 and math.isfinite(nominal_mps)):
            raise ConfigError(f"nominal speed must be a positive number of m/s, got {nominal_mps!r}")
        self.terrain = terrain
        self.nominal = float(nominal_mps)
        self.limits = limits or SpeedLimits()
        self.sight = sight
        self.entry_actuator = entry_actuator
        self.reset()

    def reset(self) -> None:
        self.commanded = self.nominal  # speed of the profile at the current time (m/s)
        self.adapted_updates = 0  # updates whose reference was re-timed
        self.min_commanded = self.nominal
        self.sight_limited_updates = 0  # updates whose profile the sight cap lowered
        self.enveloped_updates = 0  # updates whose altitude reference the sight envelope raised

    def arrival_cap_mps(self, distance_m: float, not_before_s: float) -> float:
        """The largest speed cap c (m/s) under which a profile from the speed commanded now, changing speed
        toward c at ``decel_mps2`` / ``accel_mps2`` and then holding it, covers ``distance_m`` (m) in no less
        than ``not_before_s`` (s); inf when the nominal speed already does, ``min_speed_mps`` when no cap
        does (module docstring, "Arrival")."""
        lim, v0 = self.limits, self.commanded

        def duration(c: float) -> float:
            a = lim.decel_mps2 if c < v0 else lim.accel_mps2
            change_m = abs(v0 * v0 - c * c) / (2.0 * a)
            if distance_m <= change_m:  # still changing speed when the distance is covered
                v_end = math.sqrt(max(v0 * v0 + math.copysign(2.0 * a * distance_m, c - v0), 0.0))
                return abs(v_end - v0) / a
            return abs(c - v0) / a + (distance_m - change_m) / c

        if duration(self.nominal) >= not_before_s:
            return math.inf
        lo, hi = lim.min_speed_mps, self.nominal  # duration falls as c rises
        if duration(lo) <= not_before_s:
            return lo
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if duration(mid) >= not_before_s else (lo, mid)
        return lo

    def _slope_limits(self, s: np.ndarray, shaped_h: np.ndarray) -> np.ndarray:
        """v_lim (m/s) at the samples (arc length s, m): the nominal speed capped by the climb and descent rates
        on the slope of the altitude reference ``shaped_h`` (m) of the segment ending at each sample."""
        lim, ds = self.limits, np.diff(s)
        slope = np.zeros_like(s)
        ok = ds > 1e-9
        slope[1:][ok] = np.diff(shaped_h)[ok] / ds[ok]
        v = np.full(len(s), self.nominal)
        up, down = slope > 0, slope < 0
        v[up] = np.minimum(v[up], lim.climb_mps / slope[up])
        v[down] = np.minimum(v[down], lim.descent_mps / -slope[down])
        return v

    def _slow_ahead(self, v: np.ndarray, ds: np.ndarray) -> np.ndarray:
        """The backward pass, in place: v(s) ≤ √(v(s')² + 2 a_d (s' − s)), so a slowdown starts ahead of its limit."""
        for i in range(len(v) - 2, -1, -1):
            v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * self.limits.decel_mps2 * ds[i]))
        return v

    def entry_speed_mps(self, path: ReferenceHorizon, level: bool = False) -> float:
        """The speed (m/s) at which a flight enters at the start of ``path`` (the reference as drawn from the start):
        the climb and descent limits of the path made reachable by the backward pass — the speed the profile would
        have brought it in at, had it arrived along it — and, for a ``level`` entry with an ``entry_actuator``, no
        faster than the speed whose entry loss behind that actuator is ``loss_max_m`` (module docstring, "Entry")."""
        s = arc_length(path.n, path.e)
        v = float(max(self._slow_ahead(self._slope_limits(s, path.h), np.diff(s))[0], self.limits.min_speed_mps))
        act = self.entry_actuator
        if not level or act is None:
            return v
        start, heading = (float(path.n[0]), float(path.e[0])), float(path.psi[0])

        def loss(speed: float) -> float:
            return act.loss_m(self.terrain, start, heading, speed)

        if loss(v) <= act.loss_max_m:
            return v
        lo, hi = self.limits.min_speed_mps, v  # the loss grows with the speed: bisect for the largest that keeps it
        if loss(lo) > act.loss_max_m:
            return lo
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if loss(mid) <= act.loss_max_m else (lo, mid)
        return lo

    def start_at(self, speed_mps: float) -> None:
        """Enter at ``speed_mps`` (m/s; :meth:`entry_speed_mps`): the speed commanded now, restored from there."""
        self.commanded = float(speed_mps)
        self.min_commanded = min(self.min_commanded, self.commanded)

    def profile(self, path: ReferenceHorizon, shaped_h: np.ndarray,
                not_before: tuple = ()) -> tuple[np.ndarray, np.ndarray]:
        """(s, v): arc length along the path's samples (m) and the speed profile there (m/s); ``not_before``:
        (sample index, s) pairs, samples not to be reached sooner (module docstring, "Arrival")."""
        lim = self.limits
        s = arc_length(path.n, path.e)
        ds = np.diff(s)
        v = self._slope_limits(s, shaped_h)
        if self.sight is not None:
            cap = self.sight.speed_cap_mps(self.sight.seen_distance_m(s, path.n, path.e), lim.climb_mps)
            if cap < self.nominal:
                self.sight_limited_updates += 1
                v = np.minimum(v, cap)
        for index, not_before_s in not_before:
            if 0 < index < len(s):
                v[: index + 1] = np.minimum(v[: index + 1], self.arrival_cap_mps(float(s[index]), not_before_s))
        v = np.maximum(v, lim.min_speed_mps)
        if self.commanded >= self.nominal and np.all(v >= self.nominal):
            return s, v  # nothing binds: the nominal speed throughout (the passes below would give the same)
        self._slow_ahead(v, ds)
        v[0] = self.commanded  # from the speed commanded now: never a step in speed
        for i in range(1, len(s)):  # restore no faster than accel_mps2, slow down no harder than decel_mps2
            lo = math.sqrt(max(v[i - 1] ** 2 - 2.0 * lim.decel_mps2 * ds[i - 1], 0.0))
            hi = math.sqrt(v[i - 1] ** 2 + 2.0 * lim.accel_mps2 * ds[i - 1])
            v[i] = min(max(v[i], lo), hi)
        return s, v

    def reachable_mps(self, s: np.ndarray, vehicle_mps: float) -> np.ndarray:
        """√(v_x² + 2 a_a s) (m/s): the speed a restore at ``accel_mps2`` from the vehicle's speed v_x
        (m/s along the path; negative counts as 0) reaches after s metres (module docstring)."""
        v0 = max(float(vehicle_mps), 0.0)
        return np.sqrt(v0 * v0 + 2.0 * self.limits.accel_mps2 * s)

    def adapt(self, path: ReferenceHorizon, shaped: ReferenceHorizon, dt: float,
              update_period_s: float, vehicle_mps: float | None = None,
              not_before: tuple = ()) -> ReferenceHorizon | None:
        """The path re-timed to the speed profile, or None when the nominal timing stands.

        ``path``: the reference as drawn (nominal speed); ``shaped``: the same after obstacle shaping
        (its altitudes give the climbs); ``dt``: sample
        period (s); ``update_period_s``: time until the next update (advances the commanded speed);
        ``vehicle_mps``: the vehicle's ground speed along the path now (:func:`along_path_speed`; None:
        the profile is not capped by it); ``not_before``: (sample index of ``path``, s) pairs, samples not to be
        reached sooner (the obstacle guidance's wire zones, :attr:`AvoidanceInfo.not_before`).
        """
        shaped_h = shaped.h
        if self.sight is not None:
            shaped_h = self.sight.hold_seen_trend(arc_length(path.n, path.e), path.n, path.e, shaped.h)
        s, commanded = self.profile(path, shaped_h, not_before)
        v = commanded if vehicle_mps is None else np.minimum(commanded, self.reachable_mps(s, vehicle_mps))
        if np.all(v >= self.nominal) and self.commanded >= self.nominal:
            if self.sight is None:
                return None
            held = shaped_h if shaped is path else self.sight.hold_seen_trend(s, path.n, path.e, path.h)
            h = self.sight.envelope(held, dt)  # without obstacles the path is the shaped one, held above
            if np.array_equal(h, path.h):
                return None
            self.enveloped_updates += 1
            return replace(path, h=h)
        t = _arrival_times(s, v)
        tk = np.arange(len(s)) * dt
        sk = np.interp(tk, t, s)  # where the profile is k·dt from now (the path's end caps it)
        n = np.interp(sk, s, path.n)
        e = np.interp(sk, s, path.e)
        psi = np.interp(sk, s, np.unwrap(path.psi))
        ground = self.terrain.elevation(n, e)
        h = ground + np.interp(sk, s, path.h - path.terrain)
        if self.sight is not None:
            h_env = self.sight.envelope(self.sight.hold_seen_trend(sk, n, e, h), dt)
            self.enveloped_updates += int(not np.array_equal(h_env, h))
            h = h_env
        t_c = t if v is commanded else _arrival_times(s, commanded)
        self.commanded = float(np.interp(min(update_period_s, tk[-1]), t_c, commanded))
        self.adapted_updates += 1
        self.min_commanded = min(self.min_commanded, float(v.min()))
        return replace(path, n=n, e=e, h=h, psi=psi, terrain=ground)


def arc_length(n: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Cumulative distance (m) along the points (n, e) (m), 0 at the first."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(n), np.diff(e)))])


def _arrival_times(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Time (s) at which a profile of speeds v (m/s) at arc lengths s (m) reaches each sample: trapezoidal
    in 1/v, exact for v linear in s only; the samples are ~V·dt apart, so the error is second order in
    the speed change per sample."""
    return np.concatenate([[0.0], np.cumsum(2.0 * np.diff(s) / (v[:-1] + v[1:]))])


def along_path_speed(path: ReferenceHorizon, velocity_ned) -> float | None:
    """Ground speed (m/s) of ``velocity_ned`` along the path's first segment; None when that segment has
    no length (a path that does not move)."""
    dn, de = float(path.n[1] - path.n[0]), float(path.e[1] - path.e[0])
    length = math.hypot(dn, de)
    if length < 1e-9:
        return None
    return (float(velocity_ned[0]) * dn + float(velocity_ned[1]) * de) / length

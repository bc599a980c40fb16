"""Obstacle constraints and reference shaping (thesis ch. 6), as MPC output rows.

At every MPC update :class:`ObstacleAvoidance` takes the reference drawn to
the goal (straight line or spline search, redrawn from the current position
— thesis §3.1, Figs. 3-2/3-3, so it returns to the goal once an obstacle is
passed) and the obstacles the sensor has seen, and returns the reference to
track and :class:`~noe.control.constraints.OutputConstraints` rows on the
predicted outputs y_k = [n, e, h, ψ], k = 1 … N_P.

Go-over (wires, §6.1)
    Floor: at every step whose reference point is within ``wire_zone_m``
    (plan distance) of a known wire, h_k ≥ h_wire + ``wire_margin_m``
    (h_wire = the wire's altitude at the nearest point, sag included).
    Reference: at every step within ``wire_zone_m + lead`` of the wire the
    altitude reference is raised to that floor + ``ref_above_floor_m``, so
    the climb starts ``lead`` before the floor steps up (Fig. 6-3) — and
    never higher at step k than the vehicle's own height +
    ``ref_above_floor_m`` + ẇ₀·t + ½·a_up·t² (t = k·dt, ẇ₀ its climb rate
    now if climbing, a_up = ``climb_accel_mps2`` = 1.5 m/s², the pull-up of
    the sight envelope, noe.guidance.speed.PULL_MPS2), nor lower than the
    reference it raises.  A wire taken inside its lead (sensed late, or
    beside the start) put the ramp's top at the first step: campaign flight
    910 (35 kts, moderate world, a wire 103 m ahead needing 20 m) started
    with the reference 14 m above the vehicle, flew full collective, swung
    ±40° in yaw and pitched to −76° (diverged); with the reach it climbs the
    parabola, the speed adaptation slows for it, and it reaches the goal.

Go-around (cylinders), the lateral method is a setting:
    ``"bounds"`` (§6.2): in the route frame (along-track u = current
    position → goal, cross-track c to the right) each cylinder of safe radius
    R = radius + ``lateral_margin_m`` bounds c at the steps whose reference
    along-track coordinate is within R + buffer of it: c ≥ c_o + R when the
    vehicle is (now) to the right of the obstacle's centre, c ≤ c_o − R when
    it is to the left — so the bound is on the vehicle's own side and the
    problem is feasible at the current position.  The route frame and the
    side are fixed when the obstacle is first used (a frame that turned with
    the redrawn reference would creep the bound onto the vehicle, and a side
    re-chosen near the centre line would flip-flop).  Every obstacle is its
    own row, so per step the closest bound on each side binds (the thesis'
    rule).  A vehicle already inside a margin (never at first sighting at
    150 m) gets a bound that recedes to where it can be at step k moving
    sideways at ``recovery_mps``, so the QP stays feasible and the clearance
    metric reports the violation.  ``bounds_reference``: the thesis keeps
    the straight reference (``"straight"``, thesis: none needed); with it
    the cost pulls the vehicle into a hard bound it rides along, which made
    this MPC diverge or go infeasible abeam of a tree at 20–30 kts, so the
    default ``"shifted"`` moves the reference points inside the band to its
    edge + ``ref_above_floor_m``, tapered (raised cosine) over V·Δc/ẇ before
    and after the band (the lateral twin of the wire ramp, ẇ =
    ``climb_rate_mps``) — and never further to the side, at step k, than
    ``ref_above_floor_m`` + ½·a_lat·(k·dt)² beyond the vehicle's own offset
    (a_lat = ``lateral_accel_mps2`` = g·tan 30°, the sideways acceleration of
    half the MPC's flyable tilt, from rest).  Without that reach a tree sensed
    with the vehicle already in its window put the reference up to R + 2 m
    aside at k = 1, a lateral jump the MPC answered (reliability campaign,
    flight 853: 38 kts, Mt. Adams) with 28° of bank and 24° of nose-down pitch
    that the tilt backtracking cut to 1/16 steps, and the vehicle sank into the
    slope.  The reach stays outside the receding bound (2 + ½·a·t² > 2·t for
    every t at a = 5.66 m/s²).
    Side: the vehicle's own side of the centre, unless that asks for a
    slalom the vehicle cannot fly against an obstacle whose side is already
    fixed (newly sensed obstacles are fixed nearest first).  A side's demand
    is ρ = Δc / (¼·a_lat·T²) — the sideways move Δc between two bounds on
    opposite sides (or from the vehicle to the bound) over the time T
    between their windows at V, against the bang-bang move at a_lat
    (``lateral_accel_mps2``); overlapping windows whose bounds exclude each
    other are ρ = ∞.  With ρ > 1 on its own side and less on the other the
    obstacle is passed on the other side.  The rule it replaces (own side
    always) sent on-path campaign flight 480 (calm, 37 kts) left of a tree
    on its line and then, 57 m on, right of a tree 6 m left of its line: a
    10 m sideways step in 3 m of along-track gap, flown at ±59° of bank into
    the second tree.
    ``"waypoint"`` (§6.3): an intermediate waypoint W1 = o ± R·ĉ orthogonal
    to the path at the safe radius; the constraint is the line through the
    vehicle's current position and W1, excluding the obstacle's side (the
    current position is on it, hence feasible at k = 0); abeam of the
    obstacle the line is replaced by the straight bound above.  The lateral
    reference is diverted through W2 = o ± 2R·ĉ until the vehicle is abeam,
    then redrawn to the goal (every approaching cylinder diverts the
    reference by what it needs; diverting around the nearest one only let an
    irrelevant tree far aside mask the one ahead).  The thesis' polyline p → W2 → goal has
    heading kinks this MPC cannot follow at speed, so the diversion is the
    straight reference shifted sideways to pass through W2, with a
    raised-cosine taper over V·Δc/ẇ before and after W2 (as the shifted
    bounds reference).

Arrival (wires)
    The reach caps the raised reference, so a wire sensed inside its lead
    shows the speed adaptation a parabola it can follow, not the wall: on
    flight 688 of the on-path campaign (31 kts, a wire 40 m above a steep
    slope, sensed 6.75 s ahead, 59 m to climb) the reference at the wire
    stayed below the floor, the floor rows went infeasible and the vehicle
    flew 38 m under the wire.  So each wire ahead also gives a time not to
    reach its zone before: T = T* + ``response_s``, T* where the reach meets
    the zone's target (the largest over the zone's samples), ½·a_up·T*² +
    ẇ₀⁺·T* + ``ref_above_floor_m`` = target − h (:meth:`wire_arrival_s`);
    T = 0 where no climb is needed, and no entry once the vehicle is inside
    the zone (too late to slow for it).
    ``AvoidanceInfo.not_before`` carries (first zone sample, T) to
    :meth:`noe.guidance.speed.SpeedAdaptation.adapt`, which slows the
    profile just enough (its "Arrival" paragraph).  A wire sensed beyond its
    lead is reached later than T at the nominal speed: nothing changes.

Constraint horizon
    Obstacle rows are set only at steps k·dt ≤ ``constraint_horizon_s``
    (5 s of the 10 s horizon).  The Laguerre basis (pole 0.97) has little
    authority late in the horizon (0.97^k: 0.4 % at k = 180), so a hard
    wire floor or lateral bound first seen at the horizon's end demanded
    huge basis weights and the closed loop went violently unstable at
    20–30 kts (pitch ±12° → 57°, then a failed QP); the reference (ramp or
    diversion) does the anticipation and the rows take over as the obstacle
    comes within 5 s.  Every update re-solves, so the obstacle is always
    constrained before it is reached.

Lead distance (default: derived, ``lead_m=None``)
    The climb of Δh (from the reference altitude to the wire floor + the
    reference offset; the largest such gain over the horizon samples near
    the wire so far — a running maximum per wire) must be finished before the
    raised floor, at speed V.
    With a detection/response delay t_r (one MPC update period + the
    vehicle's altitude response time ``response_s``) spent at constant
    altitude and then a climb along the steepest flight-path angle the
    vehicle sustains at V,

        γ_max(V) = min(γ_lim, atan(ẇ_max / V))
        lead(V, Δh) = V·t_r + Δh / tan γ_max(V)

    where ẇ_max (``climb_rate_mps``) is the sustained climb rate and γ_lim
    (``max_path_angle_deg``, 30°) the terrain flight-path angle beyond which
    the thesis' MPC became infeasible (§5.3, Table 5-4).  At low speed γ_lim
    may bind; at high speed the climb rate binds and the lead grows ∝ V².
    ẇ_max is the *closed loop's* capability, not the airframe's (3.5 g of
    thrust climbs far faster): the default 2.0 m/s is what the default MPC
    follows here — a kinked 18° climb at 30 kts (ẇ = 5 m/s) drove it
    unstable, an 18° Gaussian hill did not, a 6° ramp did not; on the
    campaign's failing cases 2.0 m/s did better than 2.5 and 3.0.
    Δh = 14 m (a 15 m wire, 5 m margin, 2 m reference offset, 6 m AGL),
    t_r = 1.5 s: 10 kts → 44 m, 20 kts → 88 m, 30 kts → 131 m, 40 kts →
    175 m — the thesis' fixed 25 m is too short above ~10 kts for this
    controller, and beyond ~33 kts the lead exceeds the 150 m sensing range
    (the ramp then starts at first sighting, part of it cut off).

    With the derived lead the raised reference is a ramp (``ref_shape =
    "ramp"``): the target altitude within V·t_r of the floor zone, descending
    at γ_max(V) farther out, so it starts exactly ``lead`` before the zone
    (and mirrors after the wire); the ramp is a raised cosine with mean slope
    tan γ_max (no kinks).  ``lead_m`` fixes the lead instead (the thesis:
    25 m), the raised-cosine ramp then spanning the whole lead;
    ``ref_shape = "step"`` gives the thesis' jump at the lead (fixed or
    derived) — this MPC does not follow a 15 m step at any speed tested
    (see the obstacles study), hence the ramp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from noe.control.constraints import QP_INF, OutputConstraints
from noe.errors import ConfigError
from noe.guidance.speed import PULL_MPS2
from noe.obstacles.model import Cylinder, ObstacleSet, Wire
from noe.obstacles.sensing import DEFAULT_SENSOR_RANGE_M, RangeSensor
from noe.units import wrap_angle as wrap

LATERAL_METHODS = ("bounds", "waypoint")
LINE_TOLERANCE_M = 0.5


@dataclass(frozen=True)
class AvoidanceConfig:
    """Settings of the obstacle guidance (SI units)."""

    lateral: str = "bounds"  # "bounds" (§6.2) or "waypoint" (§6.3)
    sensor_range_m: float = DEFAULT_SENSOR_RANGE_M
    lateral_margin_m: float = 5.0  # safe radius = cylinder radius + this
    wire_margin_m: float = 5.0  # floor = wire altitude + this
    wire_zone_m: float = 10.0  # plan half-width around a wire where the floor is raised
    ref_above_floor_m: float = 2.0  # raised reference = floor + this
    lead_m: float | None = None  # None: derived from speed and climb capability (module docstring)
    ref_shape: str = "ramp"  # "ramp": climb at γ_max to the raised reference; "step": the thesis' jump
    climb_rate_mps: float = 2.0  # ẇ_max, sustained climb rate for the lead derivation
    max_path_angle_deg: float = 30.0  # γ_lim
    response_s: float = 1.0  # altitude response time added to one update period
    lateral_buffer_s: float = 1.0  # along-track window beyond R: max(10 m, V·this)
    bounds_reference: str = "shifted"  # "shifted" (reference moved into the band) or "straight" (thesis §6.2)
    recovery_mps: float = 2.0  # lateral speed assumed when the vehicle is already inside a margin
    lateral_accel_mps2: float = 5.66  # the shifted reference's sideways reach ½ a t² (g·tan 30°; docstring)
    climb_accel_mps2: float = PULL_MPS2  # the raised reference's upward reach ½ a t² from the vehicle (docstring)
    constraint_horizon_s: float = 5.0  # obstacle rows only at k·dt ≤ this (see "Constraint horizon")

    def __post_init__(self):
        if self.bounds_reference not in ("shifted", "straight"):
            raise ConfigError(f"bounds reference must be 'shifted' or 'straight', got {self.bounds_reference!r}")
        if self.ref_shape not in ("ramp", "step"):
            raise ConfigError(f"wire reference shape must be 'ramp' or 'step', got {self.ref_shape!r}")
        if self.lateral not in LATERAL_METHODS:
            raise ConfigError(f"lateral avoidance method must be one of {LATERAL_METHODS}, got {self.lateral!r}")
        for name in ("sensor_range_m", "wire_zone_m", "climb_rate_mps", "max_path_angle_deg", "constraint_horizon_s",
                     "recovery_mps", "lateral_accel_mps2", "climb_accel_mps2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"obstacle setting {name} must be positive, got {v}")
        for name in ("lateral_margin_m", "wire_margin_m", "ref_above_floor_m", "response_s", "lateral_buffer_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"obstacle setting {name} must be non-negative, got {v}")
        if self.lead_m is not None and not (math.isfinite(self.lead_m) and self.lead_m >= 0):
            raise ConfigError(f"obstacle lead_m must be non-negative (or None for the derived lead), got {self.lead_m}")


def max_path_angle_rad(speed_mps: float, cfg: AvoidanceConfig) -> float:
    """γ_max(V) = min(γ_lim, atan(ẇ_max / V))."""
    return min(math.radians(cfg.max_path_angle_deg), math.atan(cfg.climb_rate_mps / speed_mps))


def derived_lead_m(speed_mps: float, climb_m: float, update_period_s: float, cfg: AvoidanceConfig) -> float:
    """lead(V, Δh) = V·t_r + Δh / tan γ_max(V) (module docstring)."""
    gamma = max_path_angle_rad(speed_mps, cfg)
    return speed_mps * (update_period_s + cfg.response_s) + max(climb_m, 0.0) / math.tan(gamma)


def smooth_ramp(distance_m: np.ndarray, length_m: float, top: np.ndarray, base: np.ndarray) -> np.ndarray:
    """``top`` at distance ≤ 0, ``base`` at distance ≥ length, a raised cosine between (mean slope
    (top − base)/length; no kinks, which the MPC cannot follow at speed)."""
    if length_m <= 1e-9:
        return np.where(distance_m <= 0.0, top, base)
    x = np.clip(distance_m / length_m, 0.0, 1.0)
    w = 0.5 * (1.0 + np.cos(np.pi * x))
    return base + w * (top - base)


@dataclass
class AvoidanceInfo:
    """What the last update did (for logs and tests)."""

    rows: int = 0
    wire_steps: int = 0
    lateral_steps: int = 0
    lead_m: float = 0.0
    diverted: bool = False
    sides: dict = field(default_factory=dict)
    not_before: list = field(default_factory=list)  # (sample index, s): wire zones not to be reached sooner


class ObstacleAvoidance:
    """Sensor + constraint generation + reference shaping for one flight.

    ``world`` holds the obstacles that exist (placed on the terrain); only
    what ``sensor`` has seen shapes the constraints.
    """

    def __init__(self, world: ObstacleSet, terrain, goal_ne, speed_mps: float, agl_m: float,
                 update_period_s: float, config: AvoidanceConfig | None = None, sensor=None):
        self.world = world if isinstance(world, ObstacleSet) else ObstacleSet(list(world))
        self.cfg = config or AvoidanceConfig()
        self.terrain = terrain
        self.goal = np.asarray(goal_ne, dtype=float)
        self.speed, self.agl, self.update_period = float(speed_mps), float(agl_m), float(update_period_s)
        self.sensor = sensor or RangeSensor(self.world.obstacles, self.cfg.sensor_range_m)
        self.reset()

    def reset(self) -> None:
        self.sensor.reset()
        self._side: dict[int, tuple] = {}
        self._climb: dict[int, float] = {}
        self.info = AvoidanceInfo()

    @property
    def known(self) -> list:
        return self.sensor.known

    def sense(self, x_neh, t: float) -> list:
        return self.sensor.update(x_neh, t)

    def lead_for(self, climb_m: float) -> float:
        if self.cfg.lead_m is not None:
            return self.cfg.lead_m
        return derived_lead_m(self.speed, climb_m, self.update_period, self.cfg)

    # -- lateral ---------------------------------------------------------------------------------
    def _frame(self, p: np.ndarray):
        d = self.goal - p
        L = float(np.hypot(*d))
        u = d / L if L > 1e-9 else np.array([1.0, 0.0])
        return u, np.array([-u[1], u[0]])

    def _obstacle_frame(self, ob: Cylinder, p: np.ndarray):
        """(u, r, side) of a cylinder, fixed when first used: the route frame then (current position →
        goal) and the side to pass it on (+1: right of its centre; :meth:`_choose_side`)."""
        key = id(ob)
        if key not in self._side:
            u, r = self._frame(p)
            self._side[key] = (u, r, self._choose_side(ob, p, u, r))
        return self._side[key]

    def _side_demand(self, ob: Cylinder, side: float, p: np.ndarray, u: np.ndarray, r: np.ndarray) -> float:
        """The largest lateral-acceleration demand ρ of passing ``ob`` on ``side`` (module docstring,
        "Side"): ρ = Δc / (¼·a_lat·T²) over the move from the vehicle to the bound and over each
        transition between this bound and an already-fixed one on the other side; ρ > 1: not flyable
        (∞ where two windows overlap with bounds that exclude each other)."""
        cfg = self.cfg
        buffer = max(10.0, self.speed * cfg.lateral_buffer_s)
        capacity = 0.25 * cfg.lateral_accel_mps2 / (self.speed * self.speed)  # Δc ≤ capacity · (along gap)²
        R = ob.radius_m + cfg.lateral_margin_m
        a_o, c_o = float(u @ [ob.n, ob.e]), float(r @ [ob.n, ob.e])
        bound = c_o + side * R  # side·c ≥ side·bound

        def demand(move_m: float, gap_m: float) -> float:
            if move_m <= 0.0:
                return 0.0
            return math.inf if gap_m <= 0.0 else move_m / (capacity * gap_m * gap_m)

        a_v, c_v = float(u @ p), float(r @ p)
        worst = demand(side * (bound - c_v), a_o - R - buffer - a_v)
        for other in self.known:
            fixed = self._side.get(id(other))
            if fixed is None or not isinstance(other, Cylinder) or fixed[2] == side:
                continue  # same side: one bound holds both, no transition
            R_i = other.radius_m + cfg.lateral_margin_m
            a_i, c_i = float(u @ [other.n, other.e]), float(r @ [other.n, other.e])
            if a_i + R_i + buffer < a_v:
                continue  # passed
            bound_i = c_i + fixed[2] * R_i
            gap = abs(a_o - a_i) - (R + buffer) - (R_i + buffer)
            worst = max(worst, demand(side * (bound - bound_i), gap))
        return worst

    def _choose_side(self, ob: Cylinder, p: np.ndarray, u: np.ndarray, r: np.ndarray) -> float:
        """The vehicle's own side of ``ob``'s centre, unless that side asks for an unflyable slalom
        (:meth:`_side_demand` > 1) against an obstacle whose side is already fixed and the other side
        asks for less."""
        own = 1.0 if float(r @ p) >= float(r @ [ob.n, ob.e]) else -1.0
        own_demand = self._side_demand(ob, own, p, u, r)
        if own_demand > 1.0 and self._side_demand(ob, -own, p, u, r) < own_demand:
            return -own
        return own

    def _lateral(self, p, ref, n_steps):
        """(reference, step, coeffs, lower, upper) for the known cylinders."""
        cfg = self.cfg
        buffer = max(10.0, self.speed * cfg.lateral_buffer_s)
        k = np.arange(1, n_steps + 1)
        line_rows, bound_rows, shifts, shift_dirs = [], [], [], []
        diverts = []  # every approaching obstacle whose W2 the reference must pass
        cylinders = [o for o in self.known if isinstance(o, Cylinder)]
        u_now, _ = self._frame(p)
        for ob in sorted((o for o in cylinders if id(o) not in self._side), key=lambda o: float(u_now @ [o.n, o.e])):
            self._obstacle_frame(ob, p)  # sides of the newly sensed fixed nearest first (each sees the nearer ones)
        for ob in cylinders:
            u, r, side = self._obstacle_frame(ob, p)
            a_v, c_v = float(u @ p), float(r @ p)
            a_k = ref.n[1:] * u[0] + ref.e[1:] * u[1]
            o = np.array([ob.n, ob.e])
            R = ob.radius_m + cfg.lateral_margin_m
            a_o, c_o = float(u @ o), float(r @ o)
            if a_v > a_o + R + buffer:
                continue  # passed
            self.info.sides[ob.name or str(id(ob))] = side
            window = (a_k >= a_o - R - buffer) & (a_k <= a_o + R + buffer)
            approaching = a_v < a_o - 0.5 * R
            if cfg.lateral == "waypoint" and approaching:
                w1 = o + side * R * r
                t = w1 - p
                tl = float(np.hypot(*t))
                if tl > 1e-6:
                    nrm = np.array([-t[1], t[0]]) / tl
                    if nrm @ (o - p) > 0:
                        nrm = -nrm
                    # the line passes through the vehicle: the first update period's steps are left
                    # free and the line sits LINE_TOLERANCE_M toward the obstacle, so the QP is not
                    # degenerate at k = 1 (the previous update's line held those steps)
                    first = max(int(round(self.update_period / self._dt)), 1)
                    steps = np.nonzero((a_k <= a_o + R + buffer) & (k > first))[0]
                    line_rows.append((steps, nrm, float(nrm @ p) - LINE_TOLERANCE_M))
                if a_v < a_o:
                    diverts.append((a_o, side, r, c_o + side * 2.0 * R))
            elif np.any(window):
                # bound on the vehicle's side; if the vehicle is already inside the margin the bound
                # recedes to where it can be at step k (lateral speed cfg.recovery_mps) — stays feasible
                reach = side * (c_v - c_o) + cfg.recovery_mps * k[window] * self._dt
                bound = c_o + side * np.minimum(R, reach)
                bound_rows.append((np.nonzero(window)[0], side * r, side * bound))
                if cfg.bounds_reference == "shifted":
                    c_k = ref.n[1:] * r[0] + ref.e[1:] * r[1]
                    want = c_o + side * (R + cfg.ref_above_floor_m)
                    need = np.maximum(side * (want - c_k), 0.0)
                    # no further from the vehicle's side offset than it can move sideways by step k from
                    # rest (½ a_lat t², a_lat = cfg.lateral_accel_mps2) + the reference's offset beyond the bound
                    t_k = k * self._dt
                    reach_ref = side * (c_v - c_k) + cfg.ref_above_floor_m + 0.5 * cfg.lateral_accel_mps2 * t_k * t_k
                    need = np.minimum(need, np.maximum(reach_ref, 0.0))
                    # full shift over the bounded window, raised-cosine taper over the lateral lead
                    # V·Δc/ẇ_lat before and after it (a lateral step is as unflyable as a vertical one)
                    outside = np.maximum(np.maximum(a_o - R - buffer - a_k, a_k - (a_o + R + buffer)), 0.0)
                    taper = self.speed * float(np.max(need, initial=0.0)) / cfg.climb_rate_mps
                    push = need * smooth_ramp(outside, taper, np.ones_like(need), np.zeros_like(need))
                    if np.any(push > 0):
                        shifts.append(side * push)
                        shift_dirs.append(r)
        for a_o, side, r, want in diverts:  # through W2 (abeam, 2R aside), raised-cosine taper around it
            u = np.array([r[1], -r[0]])
            a_k = ref.n[1:] * u[0] + ref.e[1:] * u[1]
            c_k = ref.n[1:] * r[0] + ref.e[1:] * r[1]
            need = np.maximum(side * (want - c_k), 0.0)
            taper = self.speed * float(np.max(need, initial=0.0)) / cfg.climb_rate_mps
            push = need * smooth_ramp(np.abs(a_k - a_o), taper, np.ones_like(need), np.zeros_like(need))
            if np.any(push > 0):
                shifts.append(side * push)
                shift_dirs.append(r)
                self.info.diverted = True
        if shifts:  # "shifted" bounds reference: points inside a safe band moved to its edge (+ offset)
            from dataclasses import replace as _replace

            dn = np.zeros(n_steps + 1)
            de = np.zeros(n_steps + 1)
            for sh, rr in zip(shifts, shift_dirs):
                dn[1:] += sh * rr[0]
                de[1:] += sh * rr[1]
            n_new, e_new = ref.n + dn, ref.e + de
            ground = self.terrain.elevation(n_new, e_new)
            # ψ turns with the path (eq. 13): add the change of the segment headings (keeps target pointing).
            # The first segment runs from the vehicle's own (unshifted) position to the shifted k = 1: its
            # change is the shift's jump (up to atan(2 m / V·dt), 60° at 45 kts), not the path's turn, so
            # k = 1 takes the next segment's (campaign flight 114: ψ_ref[1] 26° off ψ_ref[0] and ψ_ref[2]
            # at every update, which the heading weight chased into a yaw oscillation)
            turn = np.zeros(n_steps + 1)
            turn[1:] = wrap(np.arctan2(np.diff(e_new), np.diff(n_new)) - np.arctan2(np.diff(ref.e), np.diff(ref.n)))
            if n_steps >= 2:
                turn[1] = turn[2]
            ref = _replace(ref, n=n_new, e=e_new, h=ref.h - ref.terrain + ground, terrain=ground, psi=ref.psi + turn)
        steps, coeffs, lo, hi = [np.zeros(0, int)], [np.zeros((0, 4))], [np.zeros(0)], [np.zeros(0)]
        for st, nrm, value in bound_rows:  # side·r·y ≥ side·bound
            steps.append(st + 1)
            coeffs.append(np.tile([nrm[0], nrm[1], 0.0, 0.0], (len(st), 1)))
            lo.append(value)
            hi.append(np.full(len(st), QP_INF))
        for st, nrm, value in line_rows:
            steps.append(st + 1)
            coeffs.append(np.tile([nrm[0], nrm[1], 0.0, 0.0], (len(st), 1)))
            lo.append(np.full(len(st), value))
            hi.append(np.full(len(st), QP_INF))
        n_rows = sum(len(s) for s in steps)
        self.info.lateral_steps = n_rows
        rows = OutputConstraints(np.concatenate(steps).astype(int), np.vstack(coeffs).reshape(-1, 4),
                                 np.concatenate(lo), np.concatenate(hi))
        return ref, rows

    # -- go-over ---------------------------------------------------------------------------------
    def _over(self, ref, n_steps, altitude_m=None, climb_mps=0.0):
        cfg = self.cfg
        wires = [o for o in self.known if isinstance(o, Wire)]
        floor = np.full(n_steps + 1, -np.inf)
        h_new = ref.h.copy()
        lead_used = 0.0
        for w in wires:
            d, h_wire = w.plan_nearest(ref.n, ref.e)
            f = h_wire + cfg.wire_margin_m
            target = f + cfg.ref_above_floor_m
            # Δh: the largest gain from the terrain-following reference to the raised one over the
            # horizon samples near the wire, as a running maximum per wire (recomputed from scratch it
            # dropped as samples left the wire's neighbourhood and the reference fell 18 m at once)
            key = id(w)
            near = d <= cfg.wire_zone_m + cfg.sensor_range_m
            now = float(np.max((target - ref.h)[near])) if np.any(near) else -math.inf
            self._climb[key] = max(self._climb.get(key, -math.inf), now)
            climb = max(self._climb[key], 0.0)
            lead = self.lead_for(climb)
            lead_used = max(lead_used, lead)
            zone = d <= cfg.wire_zone_m
            floor[zone] = np.maximum(floor[zone], f[zone])
            if altitude_m is not None and not zone[0] and np.any(zone[1:]):  # in the zone already: too late to slow
                first = 1 + int(np.argmax(zone[1:]))
                self.info.not_before.append(
                    (first, self.wire_arrival_s(float(np.max(target[zone])) - altitude_m, climb_mps)))
            if cfg.ref_shape == "step":
                raise_ = d <= cfg.wire_zone_m + lead
                h_new[raise_] = np.maximum(h_new[raise_], target[raise_])
            elif cfg.lead_m is not None:  # fixed lead: the ramp spans the whole lead
                h_new = np.maximum(h_new, smooth_ramp(d - cfg.wire_zone_m, lead, target, ref.h))
            else:  # the derived lead as a ramp: level for V·t_r, then γ_max up to the target
                flat = self.speed * (self.update_period + cfg.response_s)
                length = max(climb, 0.0) / math.tan(max_path_angle_rad(self.speed, cfg))
                h_new = np.maximum(h_new, smooth_ramp(d - cfg.wire_zone_m - flat, length, target, ref.h))
        if altitude_m is not None and wires:  # the reach from the vehicle's own height (module docstring)
            t = np.arange(n_steps + 1) * self._dt
            reach = altitude_m + cfg.ref_above_floor_m + max(climb_mps, 0.0) * t + 0.5 * cfg.climb_accel_mps2 * t * t
            h_new = np.where(h_new > ref.h, np.maximum(ref.h, np.minimum(h_new, reach)), h_new)
        idx = np.nonzero(np.isfinite(floor[1:]))[0]
        self.info.wire_steps = len(idx)
        self.info.lead_m = lead_used
        rows = OutputConstraints(idx + 1, np.tile([0.0, 0.0, 1.0, 0.0], (len(idx), 1)), floor[1:][idx],
                                 np.full(len(idx), QP_INF))
        if np.any(h_new != ref.h):
            from dataclasses import replace

            ref = replace(ref, h=h_new)
        return ref, rows

    def wire_arrival_s(self, climb_m: float, climb_mps: float) -> float:
        """The earliest time (s from now) the vehicle may reach a wire's zone when its reference must climb
        ``climb_m`` (m, zone target − the vehicle's height) from a climb rate ``climb_mps`` (m/s, up): the raised
        reference's reach ``ref_above_floor_m`` + ẇ₀⁺·T + ½·a_up·T² (module docstring) meets the target at
        T*, and the closed loop follows it ``response_s`` later (module docstring, "Arrival"); 0 when no climb is
        needed (the reach starts at the target).  A sinking vehicle counts as ẇ₀ = 0, as in the reach itself: the
        time to stop its descent is not included."""
        cfg = self.cfg
        rise = climb_m - cfg.ref_above_floor_m
        if rise <= 0.0:
            return 0.0
        w0, a = max(climb_mps, 0.0), cfg.climb_accel_mps2
        return (math.sqrt(w0 * w0 + 2.0 * a * rise) - w0) / a + cfg.response_s

    @staticmethod
    def _nearest_plan_point(w: Wire, n: float, e: float) -> np.ndarray:
        pts = w.points
        p = np.array([n, e], dtype=float)
        a, ab = pts[:-1], np.diff(pts, axis=0)
        t = np.clip(((p - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-12), 0.0, 1.0)
        q = a + t[:, None] * ab
        return q[int(np.argmin(np.hypot(*(q - p).T)))]

    def shape(self, x_ne, ref, dt: float, altitude_m: float | None = None, climb_mps: float = 0.0):
        """(reference, OutputConstraints) for an MPC update at horizontal position ``x_ne``; ``altitude_m``
        (m MSL) and ``climb_mps`` (m/s, up) of the vehicle bound the raised reference's reach (module
        docstring; None: no bound)."""
        self._dt = dt
        self.info = AvoidanceInfo(sides=self.info.sides)
        p = np.asarray(x_ne, dtype=float)[:2]
        n_steps = len(ref.n) - 1
        if not self.known:
            return ref, OutputConstraints.empty()
        ref, lateral = self._lateral(p, ref, n_steps)
        ref, over = self._over(ref, n_steps, altitude_m, climb_mps)
        extra = OutputConstraints.concat([lateral, over])
        keep = extra.step * dt <= self.cfg.constraint_horizon_s + 1e-9
        if not np.all(keep):
            extra = OutputConstraints(extra.step[keep], extra.coeffs[keep], extra.lower[keep], extra.upper[keep])
        self.info.rows = len(extra)
        return ref, extra

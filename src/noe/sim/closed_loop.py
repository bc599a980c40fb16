"""The closed loop: terrain + plant + reference + controller → a RunResult.

Timing (thesis §4.2.1, §4.3.2.2): controls at 1/dt (20 Hz); the controller is
updated every N_U steps (0.5 s) from the true state (full state feedback), and
at every step the control applied is ``controller.actuate(j, x, commands)``:
the thesis' open-loop plan, or the plan plus the controller's inner feedback
on the measured state (``noe.control.interface``).

The run ends with exactly one RunStatus:
reached goal (inside the capture radius), ground collision (clearance < 0 at
a sample or between samples), obstacle collision (inside a cylinder or
through a wire's wall below the wire, checked on the chord between samples
like the ground), infeasible QP, solver failure, diverged
(non-finite state or attitude beyond ±80°), left the terrain surface, missed
the goal (passed it outside the capture radius) or the time limit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from noe.control.delay import CommandDelay
from noe.control.interface import Controller, UpdateStatus
from noe.control.mpc import BasisMPC, MPCConfig
from noe.control.supervisor import Supervisor
from noe.errors import ConfigError, TerrainError
from noe.guidance.reference import RouteLineReference, accepts_course
from noe.guidance.speed import along_path_speed
from noe.sim.metrics import flight_summary
from noe.sim.plant import HelicopterPlant
from noe.sim.result import MPC_COLUMNS, RunResult
from noe.sim.status import RunStatus
from noe.vehicle import HelicopterParams, State, course_over_ground, trim_forward, velocity_ned
from noe.vehicle.kernels import ZERO_BIAS

ATTITUDE_LIMIT_RAD = math.radians(80.0)


def quiet_fp():
    """A diverging state is detected and named by the loop; numpy's overflow warnings would be noise."""
    return np.errstate(over="ignore", invalid="ignore")
COLLISION_SUBSAMPLES = 4
"""Points checked between two samples (linear in position: over one 0.05 s step
the chord of the true path deviates by ≤ a·dt²/8 ≈ 3 mm at 1 g)."""

if TYPE_CHECKING:
    from noe.terrain import TerrainSurface


@dataclass(frozen=True)
class Route:
    """Start and goal in the local NED plane (m), and what to fly between them."""

    start_ne: tuple[float, float]
    goal_ne: tuple[float, float]
    speed_mps: float
    agl_m: float = 6.0
    capture_radius_m: float = 10.0

    def __post_init__(self):
        if not (math.isfinite(self.speed_mps) and self.speed_mps > 0):
            raise ConfigError(f"nominal speed must be positive, got {self.speed_mps} m/s")
        if not (math.isfinite(self.agl_m) and self.agl_m > 0):
            raise ConfigError(f"AGL reference must be positive, got {self.agl_m} m")
        if not self.capture_radius_m > 0:
            raise ConfigError(f"capture radius must be positive, got {self.capture_radius_m} m")
        if self.length_m <= self.capture_radius_m:
            raise ConfigError(
                f"start and goal are {self.length_m:.1f} m apart, inside the capture radius "
                f"({self.capture_radius_m} m): choose a goal farther from the start"
            )

    @property
    def length_m(self) -> float:
        """Straight-line start–goal distance (m)."""
        return float(math.hypot(self.goal_ne[0] - self.start_ne[0], self.goal_ne[1] - self.start_ne[1]))

    @property
    def heading_rad(self) -> float:
        """Heading of the start→goal line (rad from north)."""
        return math.atan2(self.goal_ne[1] - self.start_ne[1], self.goal_ne[0] - self.start_ne[0])


def initial_state(terrain: TerrainSurface, route: Route, params: HelicopterParams, speed_mps: float | None = None):
    """Trimmed level flight at the nominal speed (or ``speed_mps``, m/s) toward the goal, at AGL over the start."""
    x0, u_trim = trim_forward(route.speed_mps if speed_mps is None else speed_mps, route.heading_rad, params)
    x0 = np.array(x0, dtype=float)
    n, e = route.start_ne
    x0[State.N], x0[State.E] = n, e
    x0[State.D] = -(float(terrain.elevation(n, e)) + route.agl_m)
    return x0, np.asarray(u_trim, dtype=float)


ENTRY_FORMS = ("level", "on_path")
"""How a flight starts (its entry (``run_closed_loop(entry=…)``, ``[sim] entry``): "level" — trimmed level flight at the
nominal speed at AGL over the start (the thesis' start and noe's default); "on_path" — trimmed straight flight
along the reference's first second, at its flight-path angle, so a route that begins on a slope begins as a
segment flown mid-mission rather than as a level entry onto the slope (:func:`path_start`)."""

PLANT_STARTS = ("model_trim", "own_trim")
"""Where a truth plant that is not the model starts (``run_closed_loop(plant_start=…)``, ``[world] truth_start``):
"model_trim" — in the model's trim state and controls, so a vehicle of other mass, thrust or CG, or in wind, is
out of trim at t = 0 and the offset-free estimate starts from zero (a step disturbance at the start: the
robustness study's mismatch flights); "own_trim" — in its own steady flight at the start's ground velocity
(:meth:`noe.world.TruthPlant.trim_at`: its attitude and commands in the steady wind there, the actuators
settled) with the controller's disturbance estimate converged on it (``settle_disturbance``): a segment
flown mid-mission, as the navigation's alignment (noe.world.navigation.ALIGN_S) starts the filter.  Either
way a truth plant's actuators and delay line start at the start's commands (``plant.reset(u_start)``) — not
at the first command received, which would let the first update's command act at t = 0 without its lag,
rate limit or delay.  A plant without ``trim_at`` (the model's own, JSBSim) starts as it always did."""

PATH_START_S = 1.0
"""The stretch of the reference (s of flight) whose mean slope sets the on-path start's flight-path angle."""


def drawn_from_start(reference, route: Route, n_steps: int, dt: float):
    """The reference's ``n_steps`` samples ``dt`` s apart drawn from the route's start (along its heading, for a
    reference that takes the vehicle's course)."""
    if accepts_course(reference):
        return reference.sample(route.start_ne, n_steps, dt, route.heading_rad)
    return reference.sample(route.start_ne, n_steps, dt)


def path_start(terrain: TerrainSurface, route: Route, params: HelicopterParams, reference,
               dt: float, speed_mps: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Trim ``(x, u)`` for the "on_path" start: straight flight at the horizontal nominal speed V (or
    ``speed_mps``, m/s) along the route's heading, climbing at γ = atan(Δh / (V·t₁)), Δh the rise of the
    reference's altitude over its first t₁ = PATH_START_S seconds (drawn at V), so the airspeed is v / cos γ,
    at AGL over the start.  Raises ConfigError (from the trim) when that climb cannot be trimmed."""
    n = max(1, int(round(PATH_START_S / dt)))
    sample = drawn_from_start(reference, route, n, dt)
    gamma = math.atan2(float(sample.h[n] - sample.h[0]), route.speed_mps * n * dt)
    v = route.speed_mps if speed_mps is None else speed_mps
    x0, u0 = trim_forward(v / math.cos(gamma), route.heading_rad, params, climb_angle_rad=gamma)
    x0 = np.array(x0, dtype=float)
    x0[State.N], x0[State.E] = route.start_ne
    x0[State.D] = -(float(terrain.elevation(*route.start_ne)) + route.agl_m)
    return x0, np.asarray(u0, dtype=float)


def min_clearance_between(terrain: TerrainSurface, x_from: np.ndarray, x_to: np.ndarray,
                          n_points: int = COLLISION_SUBSAMPLES) -> tuple[float, float]:
    """Least clearance h − T(n, e) (m) on the chord from x_from to x_to (its end included),
    and the terrain elevation under x_to."""
    from noe.world.sensors import chord_clearance  # here: noe.world imports noe.sim

    w = _CHORD_W.get(n_points)
    if w is None:
        w = _CHORD_W[n_points] = np.linspace(0.0, 1.0, n_points + 2)[1:]
    pos = [State.N, State.E, State.D]
    fast = chord_clearance(terrain, x_from[pos], x_to[pos], w)  # compiled on a LocalTerrain inside the map
    if fast is not None:
        return fast
    chord = x_from[None, pos] * (1.0 - w[:, None]) + x_to[None, pos] * w[:, None]
    ground = _elevations(terrain, chord[:, 0], chord[:, 1])
    return float(np.min(-chord[:, 2] - ground)), float(ground[-1])


_CHORD_W: dict[int, np.ndarray] = {}
"""The chord's interpolation weights per ``n_points`` (np.linspace's, computed once)."""


def _elevations(terrain, n: np.ndarray, e: np.ndarray) -> np.ndarray:
    """terrain.elevation(n, e) (m): compiled on a plain LocalTerrain (noe.world.sensors.elevations, the same
    spline to round-off), the surface's own lookup otherwise or off the map (which raises TerrainError)."""
    from noe.world.sensors import elevations  # here: noe.world imports noe.sim

    return elevations(terrain, np.ascontiguousarray(n), np.ascontiguousarray(e))


def _map_under(plan_map, X: np.ndarray) -> np.ndarray:
    """The planning map's elevation (m MSL) under each state of X (NaN off the map), by the lookup that
    recorded the truth's."""
    n, e = X[:, State.N], X[:, State.E]
    inside = np.asarray(plan_map.contains(n, e), dtype=bool)
    out = np.full(len(n), np.nan)
    if inside.any():
        out[inside] = _elevations(plan_map, n[inside], e[inside])
    return out


def default_time_limit(route: Route) -> float:
    """Three times the nominal flight time plus a minute (s)."""
    return 3.0 * route.length_m / route.speed_mps + 60.0


class FlightRecorder:
    """The rows a flight leaves: one per control step (time, state, control, reference, terrain,
    floor), one per controller update (the MPC log), and the least clearances seen on the way."""

    def __init__(self, plan_lookup=None):
        self.rows: dict[str, list] = {"t": [], "x": [], "u": [], "ref": [], "terrain": [], "floor": []}
        # With a LIDAR: the fused map's elevation (m MSL) under the vehicle as it stood at each sample.
        self.plan_lookup = plan_lookup
        self.plan: list[float] = []
        self.x_est: list = []  # the estimate the controller read at each sample (runs with navigation)
        self.updates = {c: [] for c in MPC_COLUMNS}
        self.min_clearance = math.inf  # over samples (sample) and between them (chord checks)
        self.obstacle_min: dict[int, float] = {}  # least chord clearance per obstacle checked

    def sample(self, t, x, u, ref_row, ground, floor, x_est=None) -> None:
        for key, value in zip(self.rows, (t, x, u, ref_row, ground, floor)):
            self.rows[key].append(value)
        if x_est is not None:
            self.x_est.append(np.array(x_est, dtype=float))
        if self.plan_lookup is not None:
            self.plan.append(self.plan_lookup(x))
        self.min_clearance = min(self.min_clearance, -x[State.D] - ground)

    def repeat_last(self, t, x, u, ground, x_est=None) -> None:
        """The sample that ends a flight after a plant step: the reference and floor stay in force."""
        self.sample(t, x, u, self.rows["ref"][-1], ground, self.rows["floor"][-1], x_est)

    def update(self, t, info, wall_s: float) -> None:
        dist = getattr(info, "disturbance", None) or (math.nan,) * 6
        for key, value in zip(MPC_COLUMNS, (t, info.status.value, info.qp_iterations, info.qp_time_s * 1e3,
                                             wall_s * 1e3, info.cost, info.n_active, info.intervention, *dist)):
            self.updates[key].append(value)

    def result(self, status, message, route: Route, frame, settings, world, obstacles, agl_m) -> RunResult:
        rows = self.rows
        X = np.array(rows["x"])
        latlon = (np.column_stack(frame.to_geodetic(X[:, State.N], X[:, State.E])) if frame is not None
                  else np.full((len(X), 2), np.nan))
        route_doc = {
            "start_ne": list(route.start_ne), "goal_ne": list(route.goal_ne),
            "capture_radius_m": route.capture_radius_m, "agl_m": route.agl_m, "speed_mps": route.speed_mps,
            "length_m": route.length_m, "end_ne": [float(X[-1, State.N]), float(X[-1, State.E])],
            "end_time_s": float(rows["t"][-1]),
        }
        if frame is not None:
            route_doc["end_latlon"] = [float(v) for v in latlon[-1]]
        result = RunResult(
            t=np.array(rows["t"]), x=X, u=np.array(rows["u"], dtype=float), ref=np.array(rows["ref"]),
            terrain=np.array(rows["terrain"]), floor=np.array(rows["floor"]), latlon=latlon,
            mpc={c: np.array(v) for c, v in self.updates.items()}, status=status, message=message,
            settings=settings or {}, route=route_doc,
            x_est=np.array(self.x_est) if len(self.x_est) == len(X) else None,
            fused_terrain=np.array(self.plan) if self.plan_lookup is not None else None,
        )
        obstacle_doc = None
        if world is not None:
            result.obstacles = list(world)
            neh = np.column_stack([X[:, State.N], X[:, State.E], -X[:, State.D]])
            per = world.path_clearances(neh) if len(world) else np.zeros(0)
            for i, c in self.obstacle_min.items():
                per[i] = min(per[i], c)
            obstacle_doc = {"count": len(world), "sensed": len(obstacles.known),
                            "clearances_m": [float(c) for c in per], "kinds": [ob.kind for ob in world],
                            "is_wire": [not hasattr(ob, "radius_m") for ob in world]}
        result.summary = flight_summary(result, agl_m, self.min_clearance, obstacles=obstacle_doc)
        return result


# ------------------------------------------------------------------ exit checks
# Each returns (RunStatus, message) when the flight ends there, else None.  ``where`` is a callable giving
# the location text (", at n = …"): formatted only when the flight ends (the geodetic conversion it makes
# was a third of the loop's time when it was formatted at every step).

def reached_goal(x, t, goal, route: Route):
    to_goal = math.hypot(goal[0] - x[State.N], goal[1] - x[State.E])
    if to_goal <= route.capture_radius_m:
        return RunStatus.REACHED_GOAL, f"reached the goal ({to_goal:.1f} m from it) at t = {t:.2f} s"
    return None


def diverged(x_next, t, where):
    if not np.isfinite(x_next).all() or max(abs(x_next[State.PHI]), abs(x_next[State.THETA])) > ATTITUDE_LIMIT_RAD:
        return RunStatus.DIVERGED, f"non-finite state or attitude beyond ±80° at t = {t:.2f} s{where()}"
    return None


def ground_collision(clearance, t, where):
    if clearance < 0.0:
        return RunStatus.GROUND_COLLISION, f"ground collision (clearance {clearance:.2f} m) at t = {t:.2f} s{where()}"
    return None


def obstacle_collision(world, x_prev, x, t, recorder: FlightRecorder, where):
    """Chord clearances to the obstacles near the vehicle (recorded), and a collision if one is < 0."""
    if world is None or not len(world):
        return None
    near = world.near(x[State.N], x[State.E], NEAR_PAD_M)
    if not near:
        return None
    p0 = (x_prev[State.N], x_prev[State.E], -x_prev[State.D])
    per = world.chord_clearances(p0, (x[State.N], x[State.E], -x[State.D]), near)
    for i, c in per.items():
        recorder.obstacle_min[i] = min(recorder.obstacle_min.get(i, math.inf), c)
    hit = min(per, key=per.get)
    if per[hit] < 0.0:
        ob = world.obstacles[hit]
        return (RunStatus.OBSTACLE_COLLISION,
                f"obstacle collision with {ob.kind} {ob.name} (clearance {per[hit]:.2f} m) at t = {t:.2f} s{where()}")
    return None


def missed_goal(x, t, goal, route_unit, route: Route, where):
    along = (goal[0] - x[State.N]) * route_unit[0] + (goal[1] - x[State.E]) * route_unit[1]
    if along < -route.capture_radius_m:
        return RunStatus.MISSED_GOAL, f"passed the goal outside the capture radius at t = {t:.2f} s{where()}"
    return None


NEAR_PAD_M = 60.0
"""Chord checks only for obstacles whose plan box, grown by this (m), holds the vehicle."""


@dataclass
class TruthSetup:
    """Map ≠ truth (issue 13) for :func:`run_closed_loop`: the terrain the vehicle meets, and what it senses.

    ``terrain``: the truth TerrainSurface (collisions, clearances, the recorder's terrain/AGL
    columns, every metric); the loop's ``terrain`` argument is then the planning map.
    ``lidar``: a :class:`noe.world.lidar.ScanningLidar` on the truth (None: map-only flight);
    ``fused``: the :class:`noe.terrain.fused.FusedElevationMap` its scans update (the scans that
    arrived since the previous MPC update, fused at each update; the reference, the speed adaptation
    and the MPC plan on it — build them with it); ``floor``: the MPC's floor terrain (e.g.
    :class:`noe.terrain.fused.RaisedFloor`; None: the plan terrain); ``map``: the planning map
    (for the map-only figures; default the loop's ``terrain``); ``sigma_pos_*_m``: 1σ of the
    navigation position the clouds are georeferenced with; ``seed``: the LIDAR's noise stream.
    """

    terrain: object
    lidar: object = None
    fused: object = None
    floor: object = None
    map: object = None
    sigma_pos_h_m: float = 0.0
    sigma_pos_v_m: float = 0.0
    seed: int = 0


def truth_summary(result, setup: TruthSetup, plan_map, agl_m) -> dict:
    """The ``truth`` block of summary.json: the map's error under the track, clearance and AGL against the
    truth beside the map-only AGL, what the LIDAR fused and how close the fused map came to the truth.

    ``agl_m``: the AGL flown for (m; one number, or one per sample for a mission's legs).  Times (ms,
    medians, from ``result.sensing_ms``): ``lidar_scan_ms_median`` one simulated scan's cast; ``fusion_ms_median`` an
    update's fusion (its scans + spreading); ``update_ms_median`` the whole update on board
    (fusion + reference + MPC iteration), ``update_with_cast_ms_median`` that + the period's casts (the
    sensor's simulation, done on the same core here)."""
    X = result.x
    n, e, h = X[:, State.N], X[:, State.E], -X[:, State.D]
    truth_ground = result.terrain
    map_ground = result.map_terrain if result.map_terrain is not None else _map_under(plan_map, X)
    err = truth_ground - map_ground
    map_agl_err = h - map_ground - agl_m
    truth_agl_err = h - truth_ground - agl_m
    out = {
        "map_error_rms_under_track_m": float(np.sqrt(np.nanmean(err ** 2))),
        "map_error_max_abs_under_track_m": float(np.nanmax(np.abs(err))),
        "min_truth_clearance_m": float(result.summary["min_clearance_m"]),
        "agl_error_vs_truth_mean_abs_m": float(np.mean(np.abs(truth_agl_err))),
        "agl_error_vs_truth_max_abs_m": float(np.max(np.abs(truth_agl_err))),
        "agl_error_vs_map_mean_abs_m": float(np.nanmean(np.abs(map_agl_err))),
        "agl_error_vs_map_max_abs_m": float(np.nanmax(np.abs(map_agl_err))),
        "lidar": setup.lidar is not None,
        "lidar_scans": 0, "lidar_points_fused": 0, "fused_nodes_seen": 0,
        "fused_rms_vs_truth_seen_m": None, "fused_rms_vs_truth_under_track_seen_m": None,
        "map_rms_vs_truth_under_track_seen_m": None,
        "lidar_scan_ms_median": None, "fusion_ms_median": None,
        "update_ms_median": None, "update_with_cast_ms_median": None,
    }
    fused = setup.fused
    if fused is not None:
        seen = fused.seen
        out["lidar_scans"] = int(fused.scans_fused)
        out["lidar_points_fused"] = int(fused.returns_fused)
        out["fused_nodes_seen"] = int(seen.sum())
        if seen.any():
            gn, ge = fused.grid.mesh()
            d = fused.height[seen] - setup.terrain.elevation(gn[seen], ge[seen])
            out["fused_rms_vs_truth_seen_m"] = float(np.sqrt(np.mean(d ** 2)))
        inside = np.asarray(fused.contains(n, e), dtype=bool)
        under = inside & np.asarray(fused.seen_at(n, e), dtype=bool)  # the cell seen at all four corners
        if under.any():
            df = fused.elevation(n[under], e[under]) - truth_ground[under]
            out["fused_rms_vs_truth_under_track_seen_m"] = float(np.sqrt(np.mean(df ** 2)))
            out["map_rms_vs_truth_under_track_seen_m"] = float(np.sqrt(np.nanmean(err[under] ** 2)))
    times = result.sensing_ms or {}
    for key, name in (("cast", "lidar_scan_ms_median"), ("fusion", "fusion_ms_median"),
                      ("update", "update_ms_median"), ("update_cast", "update_with_cast_ms_median")):
        if len(times.get(key, ())):
            out[name] = float(np.median(times[key]))
    return out


def run_closed_loop(
    terrain: TerrainSurface,
    route: Route,
    mpc_config: MPCConfig | None = None,
    params: HelicopterParams | None = None,
    *,
    plant=None,
    solver=None,
    controller: Controller | None = None,
    reference=None,
    x0: np.ndarray | None = None,
    frame=None,
    time_limit_s: float | None = None,
    settings: dict | None = None,
    progress=None,
    obstacles=None,
    supervise: bool = False,
    speed=None,
    navigation=None,
    truth: TruthSetup | None = None,
    entry: str = "level",
    plant_start: str = "model_trim",
    continue_sensing: bool = False,
) -> RunResult:
    """Fly ``route`` over ``terrain``; never raises for a flight outcome.

    The controller is ``controller`` (any :class:`noe.control.interface.Controller`, e.g. a
    StandardMPC or an LQRTracker, built with the trim of ``initial_state``), or a BasisMPC built
    from ``mpc_config`` and ``solver`` (a QP adapter instance) — giving both a controller and
    those is an error.  ``plant`` replaces the default truth model (anything with
    ``step(x, u) -> x_next``); ``reference`` the route line joined by a feasible turn
    (``RouteLineReference``; anything with ``sample(position_ne, n_steps, dt[, course])``, e.g.
    the thesis' ``StraightLineReference``); ``x0`` the default start (trimmed level flight at
    AGL over the start, see ``initial_state``); ``frame`` (a LocalFrame) adds geodetic
    positions; ``progress(fraction)`` is called after every update with the share of the
    route flown.  ``obstacles`` (a :class:`noe.obstacles.ObstacleAvoidance`) senses at every
    update, shapes the reference and adds its output rows to the controller's QP, and its
    ``world`` (the obstacles that exist) is checked for collisions.  ``supervise`` wraps the
    controller in a :class:`noe.control.supervisor.Supervisor` (re-linearise, then a climb-away
    backup, instead of ending the flight on a failed update).  ``speed`` (a
    :class:`noe.guidance.speed.SpeedAdaptation`) re-times the reference to a speed the vehicle can
    follow ahead of steep climbs and descents (None: always the nominal speed).  ``navigation`` (a
    :class:`noe.world.navigation.Navigation`) stands between the truth and the controller: the
    reference, the obstacle shaping and the controller read its estimate, the plant, the exit checks,
    the obstacle sensor and the metrics the truth; both are recorded (None: the controller reads the
    true state).  ``truth`` (a :class:`TruthSetup`) separates the terrain met from the map planned on
    (issue 13): ``terrain`` is then the map, the exit checks, the recorder and the metrics use the
    truth, and its LIDAR (if any) updates its fused map at every update (None: today's loop, the
    map is the truth); the fused map and the LIDAR's noise stream start afresh unless
    ``continue_sensing`` (a mission's later legs: the map keeps what the earlier legs saw).
    ``entry`` (``ENTRY_FORMS``) the start when ``x0`` is not given: "level" (the thesis') or "on_path"
    (:func:`path_start`); ``plant_start`` (``PLANT_STARTS``) whether a truth plant with its own trim
    (``plant.trim_at``) starts there, its disturbance estimate settled, or in the model's trim.
    A controller whose config has ``command_delay_steps`` d > 0 (:class:`MPCConfig`) has the actuators'
    transport delay compensated (:mod:`noe.control.delay`): the guidance, the controller and its inner
    loop work from the state at which the command will act, predicted through the d commands in flight.
    """
    if entry not in ENTRY_FORMS:
        raise ConfigError(f"run_closed_loop: entry must be one of {ENTRY_FORMS}, got {entry!r}")
    if plant_start not in PLANT_STARTS:
        raise ConfigError(f"run_closed_loop: plant_start must be one of {PLANT_STARTS}, got {plant_start!r}")
    if controller is not None and (solver is not None or (
            mpc_config is not None and mpc_config != getattr(controller, "config", None))):
        raise ConfigError("run_closed_loop: give a controller, or mpc_config/solver to build one, not both "
                          "(the controller's own settings would silently win)")
    params = params or HelicopterParams()
    plan_map = terrain  # what the vehicle carries
    if truth is not None:
        plan_map = truth.map if truth.map is not None else terrain
        if truth.fused is not None:
            terrain = truth.fused  # the plan terrain: the fused map
    floor_terrain = truth.floor if truth is not None and truth.floor is not None else terrain
    met = truth.terrain if truth is not None else terrain  # the terrain the vehicle meets
    for label, (n, e) in (("start", route.start_ne), ("goal", route.goal_ne)):
        if not bool(np.all(terrain.contains(n, e))):
            raise ConfigError(f"the {label} point ({n:.1f} N, {e:.1f} E m) lies outside the terrain {terrain.bounds}")
    x, u_trim = initial_state(met, route, params)
    x_trim = x.copy()
    if x0 is not None:
        x = np.array(x0, dtype=float)
    controller = controller or BasisMPC(params, floor_terrain, u_trim, mpc_config or MPCConfig(), solver=solver,
                                        x_trim=x_trim)
    if supervise:
        controller = Supervisor(controller)
    dt, n_u = controller.dt, controller.update_steps
    plant = plant or HelicopterPlant(params, dt)
    reference = reference or RouteLineReference(terrain, route.start_ne, route.goal_ne, route.speed_mps, route.agl_m)
    wants_course = accepts_course(reference)  # turn-limited references start from the vehicle's course
    u_start = u_trim
    entry_mps = None  # the nominal speed
    if x0 is None and speed is not None:  # enter at the speed the adaptation allows there (noe.guidance.speed "Entry")
        drawn = drawn_from_start(reference, route, controller.n_steps, dt)
        entry_mps = speed.entry_speed_mps(drawn, level=entry == "level")
        if entry_mps >= route.speed_mps:
            entry_mps = None
    if x0 is None and entry == "on_path":
        x, u_start = path_start(met, route, params, reference, dt, entry_mps)
    elif x0 is None and entry_mps is not None:
        x, u_start = initial_state(met, route, params, entry_mps)
    start_note = None
    truth_plant = hasattr(plant, "trim_at")  # a TruthPlant: its own trim, actuators with state
    own_trim = plant_start == "own_trim" and x0 is None and truth_plant
    if own_trim:
        try:
            x, u_start = plant.trim_at(x, u_start)
        except ConfigError as exc:
            own_trim = False
            start_note = f"started in the model's trim: {exc}"
    if x0 is None and truth_plant:
        plant.reset(u_start)  # actuators and delay line settled at the start's commands, not at the first command
    delay_steps = getattr(getattr(controller, "config", None), "command_delay_steps", 0)
    delay = CommandDelay(params, dt, delay_steps, u_start) if delay_steps else None
    time_limit_s = time_limit_s or default_time_limit(route)
    n_max = int(math.ceil(time_limit_s / dt))
    goal = np.asarray(route.goal_ne, dtype=float)
    route_unit = (goal - np.asarray(route.start_ne, dtype=float)) / route.length_m

    world = obstacles.world if obstacles is not None else None
    if obstacles is not None:
        obstacles.reset()
    if speed is not None:
        speed.reset()
        if entry_mps is not None:
            speed.start_at(entry_mps)
    if navigation is not None:
        navigation.reset(0.0, x)
    if own_trim and hasattr(controller, "settle_disturbance"):
        controller.settle_disturbance(x if navigation is None else navigation.x_hat, u_start)
    if hasattr(controller, "note_applied"):
        controller.note_applied(u_start)  # flown until the first command (the thrust-rate rows start there)
    lidar = truth.lidar if truth is not None else None
    fused = truth.fused if truth is not None else None
    clouds, lidar_ms, fuse_ms = [], [], []
    update_ms = ([], [])  # per MPC update with the LIDAR: (fusion + reference + MPC, + the period's casts) ms
    cast_ms_period = 0.0
    if fused is not None and not continue_sensing:
        fused.reset()
    if lidar is not None:
        if not continue_sensing:
            lidar.reset(np.random.default_rng(truth.seed))
        scan_every = max(1, round(1.0 / (lidar.rate_hz * controller.dt)))
    rec = FlightRecorder(None if fused is None else (
        lambda x: float(fused.elevation(x[State.N], x[State.E])) if bool(fused.contains(x[State.N], x[State.E]))
        else math.nan))

    floor_covers = getattr(floor_terrain, "covers", None)  # noe.terrain.fused.SeenFloor: in force over seen cells

    def floor_ground(x, ground) -> float:  # the floor's terrain under the vehicle, for the record (NaN: none)
        if truth is None:
            return ground
        if floor_covers is not None and not bool(floor_covers(x[State.N], x[State.E])):
            return math.nan
        return float(floor_terrain.elevation(x[State.N], x[State.E]))

    def where(x) -> str:
        text = f", at n = {x[State.N]:.1f} m, e = {x[State.E]:.1f} m"
        if frame is not None:
            lat, lon = frame.to_geodetic(x[State.N], x[State.E])
            text += f" ({float(lat):.5f}, {float(lon):.5f})"
        return text

    status, message = RunStatus.TIME_LIMIT, f"time limit of {time_limit_s:g} s reached"
    plan, ref_h = None, None
    u = u_start.copy()  # control held when an update fails: the last applied (the start's trim before the first)
    t, end = 0.0, None
    # The whole loop under quiet_fp: a non-finite value is caught and named by its checks (diverged,
    # the QP health, the MPC), so numpy's overflow / invalid warnings would be noise (entering the
    # context once, not twice per control step: 30 µs a step).
    with quiet_fp():
        try:
            ground = float(_elevations(met, x[[State.N]], x[[State.E]])[0])  # as min_clearance_between records it
            for k in range(n_max + 1):
                j = k % n_u
                xm = x if navigation is None else navigation.x_hat  # what the navigation says now
                # what the guidance and the controller work from: the state when this step's command acts
                xc = xm if delay is None else delay.lead(xm, getattr(controller, "bias", ZERO_BIAS))
                if lidar is not None and k % scan_every == 0:  # a scan from the true pose, georeferenced by xm
                    w0 = time.perf_counter()
                    clouds.append(lidar.scan(x[[State.N, State.E, State.D]], x[[State.PHI, State.THETA, State.PSI]], t,
                                             nav_pos_ned=xm[[State.N, State.E, State.D]],
                                             nav_euler=xm[[State.PHI, State.THETA, State.PSI]]))
                    lidar_ms.append(1e3 * (time.perf_counter() - w0))
                    cast_ms_period += lidar_ms[-1]
                if j == 0:
                    fuse_now = 0.0
                    if fused is not None and clouds:  # the scans since the last update, into the plan terrain
                        w0 = time.perf_counter()
                        for cloud in clouds:
                            fused.update(cloud, truth.sigma_pos_h_m, truth.sigma_pos_v_m)
                        fused.refresh()  # the spreading now (else lazily at the reference's first query): timed
                        clouds.clear()
                        fuse_now = 1e3 * (time.perf_counter() - w0)
                        fuse_ms.append(fuse_now)
                    w_ref = time.perf_counter()
                    if wants_course:
                        ref_h = reference.sample((xc[State.N], xc[State.E]), controller.n_steps, dt,
                                                 course=course_over_ground(xc))
                    else:
                        ref_h = reference.sample((xc[State.N], xc[State.E]), controller.n_steps, dt)
                    wall = time.perf_counter()
                    ref_ms = 1e3 * (wall - w_ref)
                    shaped, extra = ref_h, None
                    v_now = velocity_ned(xc)  # ground velocity: its climb and along-path speed bound the shaping
                    climb_now = -float(v_now[2])
                    if obstacles is not None:
                        obstacles.sense((x[State.N], x[State.E], -x[State.D]), t)  # what is really in range
                        shaped, extra = obstacles.shape((xc[State.N], xc[State.E]), ref_h, dt, -xc[State.D], climb_now)
                    if speed is not None:  # slower ahead of a climb it cannot follow at speed: re-time, re-shape
                        retimed = speed.adapt(ref_h, shaped, dt, n_u * dt, vehicle_mps=along_path_speed(ref_h, v_now),
                                              not_before=obstacles.info.not_before if obstacles is not None else ())
                        if retimed is not None:
                            shaped, extra = (obstacles.shape((xc[State.N], xc[State.E]), retimed, dt, -xc[State.D],
                                                             climb_now)
                                             if obstacles is not None else (retimed, None))
                    ref_h = shaped
                    plan, info = (controller.step(xc, ref_h, extra) if extra is not None
                                  else controller.step(xc, ref_h))
                    mpc_s = time.perf_counter() - wall
                    rec.update(t, info, mpc_s)
                    if fused is not None:
                        onboard = fuse_now + ref_ms + 1e3 * mpc_s
                        update_ms[0].append(onboard)
                        update_ms[1].append(onboard + cast_ms_period)
                        cast_ms_period = 0.0
                    if plan is None:
                        status = (RunStatus.INFEASIBLE if info.status is UpdateStatus.INFEASIBLE
                                  else RunStatus.SOLVER_FAILURE)
                        message = f"MPC update failed ({info.status.value}: {info.detail}) at t = {t:.2f} s{where(x)}"
                        rec.sample(t, x, u, ref_h.output_row(0), ground,
                                   controller.floor(floor_ground(x, ground), ref_h, 0),
                                   xm if navigation is not None else None)
                        break
                    if progress is not None:
                        done = route.length_m - float(np.hypot(*(goal - x[[State.N, State.E]])))
                        progress(max(0.0, done / route.length_m))
                u = controller.actuate(j, xc, plan)
                if delay is not None:
                    delay.sent(u)
                rec.sample(t, x, u, ref_h.output_row(j), ground, controller.floor(floor_ground(x, ground), ref_h, j),
                           xm if navigation is not None else None)
                end = reached_goal(x, t, goal, route)
                if end or k == n_max:
                    break

                x_next = plant.step(x, u)
                t = (k + 1) * dt
                end = diverged(x_next, t, partial(where, x))
                if end:
                    break
                if navigation is not None:
                    navigation.step(t, x_next, u)
                clearance, ground_next = min_clearance_between(met, x, x_next)
                rec.min_clearance = min(rec.min_clearance, clearance)
                x_prev, x, ground = x, x_next, ground_next
                here = partial(where, x)  # the location text, formatted only when a check ends the flight
                end = (ground_collision(clearance, t, here)
                       or obstacle_collision(world, x_prev, x, t, rec, here)
                       or missed_goal(x, t, goal, route_unit, route, here))
                if end:
                    rec.repeat_last(t, x, u, ground, navigation.x_hat if navigation is not None else None)
                    break
            if end:
                status, message = end
        except TerrainError as exc:
            who = "the vehicle" if not bool(met.contains(x[State.N], x[State.E])) else "the MPC's predicted trajectory"
            status = RunStatus.LEFT_TERRAIN
            message = f"{who} left the terrain surface at t = {t:.2f} s{where(x)}: {exc}"
            if not rec.rows["t"] or rec.rows["t"][-1] != t:
                ref_row = rec.rows["ref"][-1] if rec.rows["ref"] else np.full(4, np.nan)
                floor = ground if ref_h is None else controller.floor(
                    ground if truth is None or not bool(floor_terrain.contains(x[State.N], x[State.E]))
                    else floor_ground(x, ground), ref_h, 0)
                rec.sample(t, x, u, ref_row, ground, floor, navigation.x_hat if navigation is not None else None)

    result = rec.result(status, message, route, frame, settings, world, obstacles, route.agl_m)
    if truth_plant:
        result.summary["plant_start"] = {"form": "own_trim" if own_trim else "model_trim",
                                         "commands": [float(v) for v in u_start], "note": start_note}
    if speed is not None:
        result.summary["speed_adaptation"] = {"updates_slowed": speed.adapted_updates,
                                              "min_speed_mps": speed.min_commanded,
                                              "entry_speed_mps": route.speed_mps if entry_mps is None else entry_mps}
        if speed.sight is not None:
            result.summary["speed_adaptation"]["updates_sight_limited"] = speed.sight_limited_updates
    if navigation is not None:
        result.navigation = navigation.log()
        result.summary["estimation"] = navigation.summary()
    if truth is not None:
        result.map_terrain = _map_under(plan_map, result.x)
        result.sensing_ms = {"cast": lidar_ms, "fusion": fuse_ms, "update": update_ms[0], "update_cast": update_ms[1]}
        result.summary["truth"] = truth_summary(result, truth, plan_map, route.agl_m)
    return result

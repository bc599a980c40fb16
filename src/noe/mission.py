"""From a Scenario to a flight: load the terrain, set up the route and the MPC, fly.

``prepare_flight`` does every check that can fail on bad input (files, points
on the terrain, settings) before anything is flown or written, so a caller can
refuse bad input without leaving output behind.

A route of waypoints ([[route.waypoint]] or a route file) is a mission (docs/missions.md): one local
frame at the first waypoint, one terrain box around all of them, and one :class:`Leg` per pair of
consecutive waypoints, flown one after another (:func:`fly`), corners flown by.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from noe.control.basis import BasisSpec, basis_matrix
from noe.control.mpc import MPCConfig
from noe.control.qp import make_solver
from noe.errors import ConfigError, TerrainError
from noe.scenario import (
    WAYPOINT_LIMITS,
    Scenario,
    check_settings,
    check_waypoint_value,
    resolve_dem_paths,
    resolve_route_file,
    resolve_truth_dem,
    speed_mps,
)
from noe.sim import Route, RunResult, default_time_limit, run_closed_loop
from noe.terrain import LocalFrame, LocalTerrain, embedded_dem_paths, read_dem
from noe.text import plural
from noe.units import kts_to_mps, mps_to_kts, wrap_angle
from noe.vehicle import HelicopterParams

MAX_TERRAIN_NODES = 4_000_000
"""Largest local terrain grid a flight builds (≈ 32 MB per layer of spline coefficients)."""
COMPUTE_S_PER_UPDATE = 6e-3
"""Wall time per MPC update with the default settings (201 steps, 5 functions) and its ten plant steps:
the demo's 583 updates took ≈ 3.5 s (6.0 s with start-up) on the shared 2-core development machine at
load 2.5.  Scaled by steps × functions, it gives the estimate printed before a flight."""
COMPUTE_S_PER_WORLD_STEP = 4e-3
"""Wall time per control step of a world other than calm (truth plant with turbulence + sensors + filter):
Mt. Adams at 10 kts with ``--world moderate`` took 66 s for 14 000 steps (7 s of it the MPC) on the
same machine at load ≈ 4."""


@dataclass
class PreparedFlight:
    """Everything a run needs, validated."""

    scenario: Scenario
    terrain: LocalTerrain
    frame: LocalFrame
    route: Route
    mpc: MPCConfig
    params: HelicopterParams
    time_limit_s: float
    settings: dict
    obstacles: object = None  # noe.obstacles.ObstacleAvoidance, or None without obstacles
    reference: object = None  # None: the straight line to the goal
    speed: object = None  # noe.guidance.speed.SpeedAdaptation, or None: always the nominal speed
    notes: list[str] = field(default_factory=list)  # approximations and import counts the user must hear of
    legs: list = field(default_factory=list)  # a mission's Legs (route, reference, speed, obstacles: the first's)
    waypoints: list = field(default_factory=list)  # a mission's MissionPoints
    truth: object = None  # noe.sim.closed_loop.TruthSetup (map ≠ truth, issue 13), or None: the map is the truth


@dataclass(frozen=True)
class MissionPoint:
    """A mission's waypoint as given: ``index`` from 1, lat/lon (deg), the speed of the leg ending here (m/s,
    None: [route] speed_kts) and its altitude (m) in ``alt_ref`` ("agl", "msl", "home"; None: [route] agl_m)."""

    index: int
    lat: float
    lon: float
    speed_mps: float | None = None
    alt_m: float | None = None
    alt_ref: str | None = None

    def label(self, source: str = "") -> str:
        return f"waypoint {self.index}{source} ({self.lat:.5f}, {self.lon:.5f})"


@dataclass
class Leg:
    """One leg of a mission: waypoint ``index`` → ``index + 1`` (numbered from 1), its route (capture radius =
    the fly-by distance at a corner), its reference, speed adaptation and obstacle guidance."""

    index: int
    route: Route
    turn_deg: float | None  # course change at the end waypoint (None: the last leg)
    reference: object = None
    speed: object = None
    obstacles: object = None


def mpc_config_from(scenario: Scenario) -> MPCConfig:
    """MPCConfig from the [mpc] and [sim] sections (control rate → dt, update period → N_U)."""
    m, s = scenario.mpc, scenario.sim
    if not (math.isfinite(s.control_rate_hz) and s.control_rate_hz > 0):
        raise ConfigError(f"[sim] control_rate_hz must be positive, got {s.control_rate_hz}")
    dt = 1.0 / s.control_rate_hz
    steps = m.update_period_s / dt
    if not (steps >= 1 and abs(steps - round(steps)) < 1e-9):
        raise ConfigError(
            f"[mpc] update_period_s = {m.update_period_s} s must be a whole number (≥ 1) of control "
            f"periods ({dt:g} s at {s.control_rate_hz:g} Hz)"
        )
    q = m.q_weights if m.q_weights is not None else (1.0, 1.0, m.tfta, 10.0)
    return MPCConfig(
        command_delay_steps=command_delay_steps(scenario, dt),
        thrust_rate_limit=m.thrust_rate_limit,
        horizon_s=m.horizon_s,
        dt=dt,
        update_steps=int(round(steps)),
        basis=BasisSpec(m.basis, m.n_basis, m.laguerre_pole),
        solver=m.solver,
        q_weights=tuple(q),
        r_weights=tuple(m.r_weights),
        cost_form=m.cost_form,
        floor_form=m.floor_form,
        floor_margin_m=m.floor_margin_m,
        state_constraints=m.state_constraints,
        slack_weight=m.slack_weight,
        basis_scaling=m.basis_scaling,
        inner_loop=m.inner_loop,
        nominal=m.nominal,
        disturbance=m.disturbance,
        trust_region=m.trust_region,
        prediction=m.prediction,
        prune=m.prune,
        shift_warm_start=m.shift_warm_start,
        simple_bounds=m.simple_bounds,
    )


def command_delay_steps(scenario: Scenario, dt: float) -> int:
    """``[mpc] command_delay_s`` in control periods of ``dt`` s: the actuators' transport delay the MPC
    compensates (noe.control.delay; 0, the default: none).  The world presets' truth vehicle has
    ``noe.world.truth.PRESET_DELAY_PERIODS`` of it; compensating it is opt-in (docs/architecture.md says what it
    fixes and what it breaks)."""
    given = scenario.mpc.command_delay_s
    steps = given / dt
    if abs(steps - round(steps)) > 1e-9:
        raise ConfigError(f"[mpc] command_delay_s = {given:g} s must be a whole number of control periods "
                          f"({dt:g} s at [sim] control_rate_hz = {1.0 / dt:g} Hz), e.g. {round(steps) * dt:g}")
    return int(round(steps))


def _dem_paths(scenario: Scenario) -> list[str]:
    out = []
    for item in resolve_dem_paths(scenario):
        if item.startswith("embedded:"):
            try:
                out += [str(p) for p in embedded_dem_paths(item)]
            except TerrainError as exc:
                raise ConfigError(str(exc)) from None
        else:
            out.append(item)
    return out


def _inner_local_box(frame: LocalFrame, dem, n_edge: int = 33):
    """Largest (n, e) rectangle inside the DEM's post extent, seen from ``frame``.

    The extent is the post rectangle in the DEM's own CRS (lon/lat for DTED, x/y for a UTM GeoTIFF):
    its edges are sampled and mapped to the local frame, so a projected raster's rotated footprint is
    not replaced by the larger lon/lat box around it."""
    west, south, east, north = dem.bounds
    xs, ys = np.linspace(west, east, n_edge), np.linspace(south, north, n_edge)
    to_local = frame.transformer_from(dem.crs)
    _, n_south = to_local.transform(xs, np.full(n_edge, south))
    _, n_north = to_local.transform(xs, np.full(n_edge, north))
    e_west, _ = to_local.transform(np.full(n_edge, west), ys)
    e_east, _ = to_local.transform(np.full(n_edge, east), ys)
    return float(np.max(n_south)), float(np.min(n_north)), float(np.max(e_west)), float(np.min(e_east))


def terrain_notes(terrain: LocalTerrain, spacing_m: float) -> list[str]:
    """What the user must hear about the terrain under the route: filled voids, resampled posts."""
    notes = []
    if terrain.voids_in_region:
        share = terrain.voids_in_region / max(terrain.posts_in_region, 1)
        notes.append(f"{terrain.voids_in_region} of the {terrain.posts_in_region} DEM posts under the route's "
                     f"terrain ({100 * share:.1f} %) were voids, filled by interpolation from their neighbours "
                     f"([terrain] voids = \"refuse\" refuses them)")
    if terrain.post_spacing_m is not None and terrain.post_spacing_m < 0.8 * spacing_m:
        notes.append(f"the DEM's {terrain.post_spacing_m:.1f} m posts are resampled to the {spacing_m:g} m local grid "
                     f"(detail finer than that is smoothed; lower --spacing-m to keep it)")
    return notes


def _reference_default(name: str) -> float:
    from noe.guidance.reference import RouteLineReference

    return float(RouteLineReference.__init__.__kwdefaults__[name])


def turn_anticipation_m(speed_mps: float, course_change_rad: float, bank_limit_rad: float | None = None,
                        g: float | None = None) -> float:
    """Distance (m) before a corner at which a bank-limited turn of ``course_change_rad`` starts so that it
    is tangent to both legs: R·tan(|Δχ|/2) with R = V²/(g tan φ_max) (φ_max, g: RouteLineReference's)."""
    phi = _reference_default("bank_limit_rad") if bank_limit_rad is None else bank_limit_rad
    g = _reference_default("g") if g is None else g
    radius = speed_mps**2 / (g * math.tan(phi))
    return radius * math.tan(abs(wrap_angle(course_change_rad)) / 2.0)


def flyby_capture_m(speed_in_mps: float, speed_out_mps: float, course_change_rad: float,
                    capture_radius_m: float) -> float:
    """Where an intermediate leg ends (m from its end waypoint): the turn anticipation distance at the
    faster of the two legs' speeds (the turn is flown by the next leg's reference while the vehicle
    still has the incoming speed), never less than ``capture_radius_m``."""
    return max(turn_anticipation_m(max(speed_in_mps, speed_out_mps), course_change_rad), capture_radius_m)


def mission_points(scenario: Scenario) -> tuple[list[MissionPoint], tuple | None, str, list[str]]:
    """(waypoints, home [lat, lon, alt m MSL] or None, source label, notes) of a mission's route:
    its [[route.waypoint]] tables or its route file (noe.formats)."""
    route_cfg = scenario.route
    if route_cfg.file is None:
        points = [MissionPoint(i, wp.lat, wp.lon, None if wp.speed_kts is None else kts_to_mps(wp.speed_kts),
                               wp.agl_m, None if wp.agl_m is None else "agl")
                  for i, wp in enumerate(route_cfg.waypoint, start=1)]
        return points, None, "", []
    from noe.formats import read_route_with_notes
    from noe.formats.qgc_plan import read_plan

    path = resolve_route_file(scenario)
    if not path.is_file():
        raise ConfigError(f"route file {str(path)!r} does not exist: fix [route] file (relative to the scenario "
                          f"file) or --route")
    home = None
    if path.suffix.lower() == ".plan":
        plan = read_plan(path)
        wps, home, notes = plan.waypoints, plan.home, list(plan.notes)
    else:
        wps, notes = read_route_with_notes(path)
    source = f" of {path.name}"
    points = [MissionPoint(i, w.lat_deg, w.lon_deg, w.speed_mps, w.alt_m, w.alt_ref) for i, w in enumerate(wps, 1)]
    for p in points:
        if p.speed_mps is not None:
            check_waypoint_value("speed_kts", mps_to_kts(p.speed_mps), p.label(source))
    return points, home, source, notes


def _check_mission_points(points: list[MissionPoint], source: str) -> None:
    if len(points) < 2:
        raise ConfigError(f"the mission{source} has {len(points)} waypoint(s): a route needs at least 2 "
                          f"(add waypoints, or give [route] start and goal)")
    for a, b in zip(points[:-1], points[1:]):
        if (a.lat, a.lon) == (b.lat, b.lon):
            raise ConfigError(f"{a.label(source)} and waypoint {b.index} are the same point: "
                              f"remove waypoint {b.index}")


def _leg_agl(p: MissionPoint, ground_m: float, home_alt_m: float, default_m: float, source: str) -> float:
    """Height above ground (m) of the leg ending at ``p``, from its altitude and frame."""
    if p.alt_ref is None:
        return default_m
    agl = {"agl": p.alt_m, "msl": p.alt_m - ground_m, "home": home_alt_m + p.alt_m - ground_m}[p.alt_ref]
    lo, hi, unit, why = WAYPOINT_LIMITS["agl_m"]
    if not (lo <= agl <= hi):
        given = {"agl": "m above the terrain", "msl": "m MSL", "home": f"m above home ({home_alt_m:.1f} m MSL)"}
        raise ConfigError(f"{p.label(source)}: altitude {p.alt_m:g} {given[p.alt_ref]} is {agl:.1f} m above the "
                          f"terrain there ({ground_m:.1f} m MSL), out of range [{lo:g}, {hi:g}] {unit} ({why}): "
                          f"give an altitude within that range of the terrain")
    return float(agl)


def _settings(scenario: Scenario, mpc: MPCConfig, v: float, start, goal, paths, time_limit: float) -> dict:
    """The settings block of summary.json common to every flight."""
    route_cfg = scenario.route
    return {
        "speed_kts": route_cfg.speed_kts,
        "speed_mps": v,
        "agl_m": route_cfg.agl_m,
        "horizon_s": mpc.horizon_s,
        "n_steps": mpc.n_steps,
        "dt_s": mpc.dt,
        "update_steps": mpc.update_steps,
        "basis": mpc.basis.family,
        "n_basis": mpc.basis.n_basis,
        "basis_label": mpc.basis.label(),
        "solver": mpc.solver,
        "cost_form": mpc.cost_form.value,
        "floor_form": mpc.floor_form.value,
        "floor_margin_m": mpc.floor_margin_m,
        "q_weights": list(mpc.q_weights),
        "r_weights": list(mpc.r_weights),
        "start_latlon": list(start),
        "goal_latlon": list(goal),
        "dem": paths,
        "spacing_m": scenario.terrain.spacing_m,
        "voids": scenario.terrain.voids,
        "time_limit_s": time_limit,
        "supervisor": scenario.sim.supervisor,
        "plant": scenario.sim.plant,
        **({"jsbsim_model": scenario.sim.jsbsim_model} if scenario.sim.plant.startswith("jsbsim:") else {}),
        "jsbsim_turbulence": scenario.sim.jsbsim_turbulence,
        "entry": scenario.sim.entry,
        "scenario": scenario.name,
        "mpc": mpc.to_dict(),  # every MPCConfig field, by group
        "world": world_settings(scenario),
    }


def _guidance_settings(scenario: Scenario, notes: list[str]) -> dict:
    g = scenario.guidance
    return {
        "planner": g.planner, "lateral_reference": g.lateral,
        "target_latlon": list(g.target) if g.target else None, "terrain_notes": list(notes),
        "speed_adaptation": ({"climb_rate_mps": g.climb_rate_mps, "descent_rate_mps": g.descent_rate_mps}
                             if g.speed_adaptation else None),
    }


def _speed_adaptation(scenario: Scenario, terrain, route: Route, sight=None):
    """The [guidance] speed adaptation at ``route``'s nominal speed, or None when it is off; ``sight``: its
    :class:`noe.guidance.speed.SightLimit` (with the LIDAR)."""
    g = scenario.guidance
    if not g.speed_adaptation:
        return None
    from noe.guidance.speed import SpeedAdaptation, SpeedLimits

    return SpeedAdaptation(terrain, route.speed_mps, SpeedLimits(climb_mps=g.climb_rate_mps,
                                                                 descent_mps=g.descent_rate_mps), sight=sight,
                           entry_actuator=_entry_actuator(scenario, route))


def _entry_actuator(scenario: Scenario, route: Route):
    """The rotor a level entry climbs through (:class:`noe.guidance.speed.EntryActuator`): in a world preset other
    than calm, the presets' nominal thrust actuator (noe.world.truth.preset_actuators) from the model's level trim
    at the nominal speed, the entry loss held to half the AGL; None under the calm preset (the model's ideal
    thrust, with or without wind: noe.world.truth.world_preset) and the JSBSim plant (its own rotor)."""
    if scenario.world.preset == "calm" or scenario.sim.plant.startswith("jsbsim:"):
        return None
    from noe.guidance.speed import EntryActuator

    return EntryActuator.preset(route.speed_mps, route.heading_rad, route.agl_m, mpc_config_from(scenario).dt)


PRIOR_SIGMA_MIN_M = 0.5
"""1σ (m) given to the fused map's prior when the map has no error model (``map_error = "none"`` with the LIDAR)."""
DEM_PRIOR_PRESET = "dted0"
"""The error preset whose σ (19.2 m) the fused map gives a map reduced from, or read beside, a truth DEM."""
FLIGHT_SCAN_ELEVATION_MIN_DEG = -60.0
"""Lowest beam row of the flight's LIDAR (deg; the library default is −25°): at 6 m AGL the raster then
reaches the ground from 3.5 m ahead, so the terrain under the vehicle is seen too (a −25° raster first
meets it 13 m ahead and leaves the start cell unseen)."""
FLIGHT_SCAN_ELEVATION_MAX_DEG = 45.0
"""Highest beam row of the flight's LIDAR (deg above the nose; the library default is +5°): up a slope of angle γ at
AGL a, a body-fixed raster whose top row is β sees the slope out to x = a / (tan γ − tan β) ahead, so with +5° the
sight up a 37° slope at 6 m AGL ended 8.8 m ahead — less than one fused cell — and the cell under the vehicle went
unseen at 3 m/s (São Tomé).  +45° keeps the slope in view up to the steepest slopes flown (45°: 37 m ahead at
+40°, the whole range on anything gentler than the top row).  The 16 rows then lie 6.6° apart, 1.6° with the 4-fold
interlace."""
FUSED_SPACING_M = 10.0
"""Node spacing (m) of the fused map (or [terrain] spacing_m when finer): on a 35° slope a return moved
half a 25 m cell along a wrong slope is metres off; at 10 m the fused map under the track came within a
metre or two of the truth where the 25 m one was 2–3.5 m off (São Tomé, DTED1 truth)."""
FLIGHT_SLOPE_SIGMA = 0.5
"""1σ of the slope a return is moved along to its node (noe.terrain.fused ``slope_sigma``): a return d m from its
node adds (0.5 d)² m² to its variance, so the returns nearest a node decide its height."""
NAV_CLOUD_SIGMA_M = (1.5, 3.0)
"""1σ horizontal / vertical (m) of the estimated position a LIDAR cloud is georeferenced with (estimated navigation;
the GNSS figures of noe.world.sensors); 0 with the true state."""
FLIGHT_SPREAD_LENGTH_MAX_M = 200.0
"""Longest innovation-spreading length (m) of the flight's fused map (the preset's L when shorter): with the
dted0 L of 900 m the unseen nodes just past the seen edge took the mean innovation of the whole seen corridor,
not their neighbours', and the map stepped by up to 13 m there (Mt. Adams dted0 at 20 kts: floor and reference
walls the MPC reacted to with ±50° of pitch); at 200 m, about the LIDAR's range, the edge follows the nearest
seen nodes (issue 13)."""


def build_truth(scenario: Scenario, dem, map_terrain: LocalTerrain, frame, n_range, e_range, spacing: float):
    """(truth LocalTerrain, its settings) of [terrain] truth_dem / map_reduce / map_error, with the map
    ``map_terrain`` beside it (the map reduced by map_reduce replaces it: returned third)."""
    from noe.terrain.fused import prior_sigma_m
    from noe.terrain.truth import MAP_ERROR_PRESETS, map_with_error, reduce_dem

    t = scenario.terrain
    the_map, truth, preset = map_terrain, map_terrain, None
    try:
        if t.map_reduce > 1:
            coarse = reduce_dem(dem, t.map_reduce)
            the_map = LocalTerrain.from_dem(coarse, frame, n_range, e_range, spacing_m=spacing)
            preset = DEM_PRIOR_PRESET
        elif t.truth_dem is not None:
            path = resolve_truth_dem(scenario)
            paths = [str(p) for p in embedded_dem_paths(path)] if path.startswith("embedded:") else [path]
            if not Path(paths[0]).exists():
                raise ConfigError(f"[terrain] truth_dem (--truth-dem) file {paths[0]!r} does not exist")
            truth = LocalTerrain.from_dem(read_dem(paths, voids=t.voids), frame, n_range, e_range, spacing_m=spacing)
            preset = DEM_PRIOR_PRESET
        elif t.map_error != "none":
            truth = map_with_error(map_terrain, t.map_error, scenario.world.seed).truth
            preset = t.map_error
    except TerrainError as exc:
        raise ConfigError(f"the truth terrain ([terrain] truth_dem / map_reduce / map_error) cannot be built over "
                          f"the route's box: {exc}") from None
    sigma = max(prior_sigma_m(preset), PRIOR_SIGMA_MIN_M) if preset else PRIOR_SIGMA_MIN_M
    spread = min(MAP_ERROR_PRESETS[preset].corr_length_m, FLIGHT_SPREAD_LENGTH_MAX_M) if preset else None
    settings = {"truth_dem": resolve_truth_dem(scenario), "map_reduce": t.map_reduce, "map_error": t.map_error,
                "seed": scenario.world.seed, "lidar": t.lidar, "prior_sigma_m": sigma, "spread_length_m": spread,
                "floor_sigma_k": t.floor_sigma_k if t.lidar else None,
                "sight_sigma_k": t.sight_sigma_k if t.lidar else None,
                "map": the_map.description, "truth": truth.description}
    return truth, the_map, settings


def _obstacle_settings(scenario: Scenario, avoidance) -> dict:
    return {
        "count": len(avoidance.world), "cylinders": len(avoidance.world.cylinders),
        "wires": len(avoidance.world.wires), "avoid": avoidance.cfg.lateral, "outside": scenario.obstacles.outside,
        "sensor_range_m": avoidance.cfg.sensor_range_m, "lateral_margin_m": avoidance.cfg.lateral_margin_m,
        "wire_margin_m": avoidance.cfg.wire_margin_m,
        "lead_m": avoidance.cfg.lead_m if avoidance.cfg.lead_m is not None else "derived",
        "wire_reference": avoidance.cfg.ref_shape,
        "random_count": scenario.obstacles.random_count, "random_seed": scenario.obstacles.random_seed,
        "corridor_m": scenario.obstacles.corridor_m, "imports": avoidance.import_notes,
    }


def prepare_flight(scenario: Scenario) -> PreparedFlight:
    """Validate a scenario and build its terrain, route and controller settings."""
    check_settings(scenario)
    paths = _dem_paths(scenario)
    for path in paths:
        if not Path(path).exists():
            raise ConfigError(f"elevation file {path!r} does not exist")
    if scenario.route.is_mission:
        return prepare_mission(scenario, paths)
    route_cfg = scenario.route
    if route_cfg.start is None or route_cfg.goal is None:
        raise ConfigError("the route needs a start and a goal: [route] start/goal in the scenario, or --start/--goal")
    if route_cfg.start == route_cfg.goal:
        raise ConfigError(f"start and goal are the same point {route_cfg.start}: give two different points")
    v = speed_mps(route_cfg)
    mpc = mpc_config_from(scenario)
    make_solver(mpc.solver)  # unknown solver or basis: fail before loading anything big
    basis_matrix(mpc.basis, mpc.n_steps, mpc.dt)
    params = _model_params(scenario)
    dem = read_dem(paths, voids=scenario.terrain.voids)
    for label, (lat, lon) in (("start", route_cfg.start), ("goal", route_cfg.goal)):
        if not dem.contains_lonlat(lon, lat):
            w, s, e, n = dem.bounds_lonlat
            raise ConfigError(
                f"the {label} point ({lat:.5f}, {lon:.5f}) is off the terrain, which covers "
                f"lat {s:.4f}…{n:.4f}, lon {w:.4f}…{e:.4f}"
            )
    frame = LocalFrame(*route_cfg.start)
    goal_n, goal_e = (float(c) for c in frame.to_local(*route_cfg.goal))
    margin = scenario.terrain.margin_m
    inner = _inner_local_box(frame, dem)
    pad = 2.0 * scenario.terrain.spacing_m  # the vehicle needs terrain around it, not a point on the edge
    for label, (n, e) in (("start", (0.0, 0.0)), ("goal", (goal_n, goal_e))):
        if not (inner[0] + pad <= n <= inner[1] - pad and inner[2] + pad <= e <= inner[3] - pad):
            lat, lon = route_cfg.start if label == "start" else route_cfg.goal
            raise ConfigError(f"the {label} point ({lat:.5f}, {lon:.5f}) is on the edge of the terrain "
                              f"({dem.describe()}): move it inside, or add the neighbouring tile")
    n_range = (max(min(0.0, goal_n) - margin, inner[0]), min(max(0.0, goal_n) + margin, inner[1]))
    e_range = (max(min(0.0, goal_e) - margin, inner[2]), min(max(0.0, goal_e) + margin, inner[3]))
    spacing = scenario.terrain.spacing_m
    nodes = ((n_range[1] - n_range[0]) / spacing + 1) * ((e_range[1] - e_range[0]) / spacing + 1)
    if nodes > MAX_TERRAIN_NODES:
        raise ConfigError(f"the route's terrain grid would have {nodes:.3g} nodes (> {MAX_TERRAIN_NODES:.0e}): raise "
                          f"[terrain] spacing_m (--spacing-m, now {spacing:g} m), lower margin_m or shorten the route")
    terrain = LocalTerrain.from_dem(dem, frame, n_range, e_range, spacing_m=spacing)
    notes = terrain_notes(terrain, spacing)
    sensing = _sensing(scenario, dem, terrain, frame, n_range, e_range, spacing)
    terrain, plan = sensing.map, sensing.plan
    route = Route(start_ne=(0.0, 0.0), goal_ne=(goal_n, goal_e), speed_mps=v, agl_m=route_cfg.agl_m,
                  capture_radius_m=route_cfg.capture_radius_m)
    time_limit = scenario.sim.time_limit_s or default_time_limit(route)
    settings = _settings(scenario, mpc, v, route_cfg.start, route_cfg.goal, paths, time_limit)
    reference = build_reference(scenario, plan, frame, route)
    settings.update(_guidance_settings(scenario, notes))
    speed = _speed_adaptation(scenario, plan, route, sensing.sight)
    avoidance = build_obstacles(scenario, plan, frame, route, mpc, ground=sensing.truth)
    if avoidance is not None:
        notes += avoidance.import_notes
        settings["obstacles"] = _obstacle_settings(scenario, avoidance)
    truth = _truth_setup(scenario, sensing, avoidance, settings)
    return PreparedFlight(scenario, terrain, frame, route, mpc, params, time_limit, settings, avoidance, reference,
                          speed, notes, truth=truth)


@dataclass
class _Sensing:
    """What a flight plans on and what it meets: ``map`` the map it carries, ``truth`` the terrain it
    meets (None: the map), ``plan`` what its guidance follows (the fused map with the LIDAR, else the map),
    ``fused`` / ``floor`` / ``sight`` the LIDAR's fused map, MPC floor and speed-vs-sight limit (or None)."""

    map: object
    plan: object
    truth: object = None
    settings: dict | None = None
    fused: object = None
    floor: object = None
    sight: object = None


def _sensing(scenario: Scenario, dem, the_map: LocalTerrain, frame, n_range, e_range, spacing: float) -> _Sensing:
    """The [terrain] truth and LIDAR keys over the flight's box (a route's or a mission's)."""
    if not scenario.terrain.has_truth:
        return _Sensing(the_map, the_map)
    truth_terrain, the_map, settings = build_truth(scenario, dem, the_map, frame, n_range, e_range, spacing)
    if not scenario.terrain.lidar:
        return _Sensing(the_map, the_map, truth_terrain, settings)
    fused, floor, sight = sensed_map(truth_terrain, the_map, settings["prior_sigma_m"], settings["spread_length_m"],
                                     spacing, scenario.terrain.floor_sigma_k, scenario.terrain.sight_sigma_k)
    # the reference and the speed adaptation follow the fused map; the MPC floor may be raised
    return _Sensing(the_map, fused, truth_terrain, settings, fused, floor, sight)


def sensed_map(truth_terrain, the_map, prior_sigma_m: float, spread_length_m, spacing_m: float,
               floor_sigma_k: float = 0.0, sight_sigma_k: float = 0.0):
    """(fused map, MPC floor terrain, speed sight limit or None) of a flight with the LIDAR.

    The fused map (:class:`noe.terrain.fused.FusedElevationMap`) covers the truth's box at
    :data:`FUSED_SPACING_M` (or ``spacing_m`` when finer), its prior the map with 1σ ``prior_sigma_m``,
    innovations spread over ``spread_length_m`` (None: not spread), returns weighted by
    :data:`FLIGHT_SLOPE_SIGMA`; the floor is it (+ ``floor_sigma_k``·σ, as :class:`~noe.terrain.fused.RaisedFloor`)
    over seen cells only (:class:`~noe.terrain.fused.SeenFloor`); the sight limit asks to climb
    ``sight_sigma_k``·σ_prior within the seen distance (None for k = 0)."""
    from noe.guidance.speed import SightLimit
    from noe.terrain.fused import FusedElevationMap, SeenFloor
    from noe.terrain.truth import LocalGrid

    h = min(FUSED_SPACING_M, spacing_m)
    n0, n1, e0, e1 = truth_terrain.bounds
    grid = LocalGrid.covering((n0, n1 - h, e0, e1 - h), h)  # whole spacings inside the truth's box
    fused = FusedElevationMap(the_map, grid, prior_sigma_m, spread_length_m=spread_length_m,
                              slope_sigma=FLIGHT_SLOPE_SIGMA)
    floor = SeenFloor(fused, floor_sigma_k)
    sight = SightLimit.from_fused(fused, sight_sigma_k * prior_sigma_m) if sight_sigma_k > 0 else None
    return fused, floor, sight


def lidar_truth_setup(truth_terrain, the_map, fused, floor=None, obstacles=(), sigma_pos_m=(0.0, 0.0), seed=0):
    """The closed loop's :class:`~noe.sim.closed_loop.TruthSetup` with the flight's LIDAR
    (rows :data:`FLIGHT_SCAN_ELEVATION_MIN_DEG` … :data:`FLIGHT_SCAN_ELEVATION_MAX_DEG`) on the truth and its
    obstacles, fusing into ``fused``."""
    from noe.sim.closed_loop import TruthSetup
    from noe.world.lidar import ScanningLidar, ScanPattern

    lidar = ScanningLidar(truth_terrain, list(obstacles),
                          pattern=ScanPattern(elevation_min_deg=FLIGHT_SCAN_ELEVATION_MIN_DEG,
                                              elevation_max_deg=FLIGHT_SCAN_ELEVATION_MAX_DEG))
    return TruthSetup(truth_terrain, lidar=lidar, fused=fused, floor=floor, map=the_map,
                      sigma_pos_h_m=sigma_pos_m[0], sigma_pos_v_m=sigma_pos_m[1], seed=seed)


def _truth_setup(scenario: Scenario, sensing: _Sensing, avoidance, settings: dict):
    """The closed loop's TruthSetup (None without a truth; ``settings["truth"]`` then set): the truth, and
    with the LIDAR its sensor (obstacles on the truth), the fused map and the MPC's floor terrain."""
    from noe.sim.closed_loop import TruthSetup

    if sensing.truth is None:
        return None
    settings["truth"] = sensing.settings
    if sensing.fused is None:
        return TruthSetup(sensing.truth, map=sensing.map)
    estimated = not scenario.world.is_calm and scenario.world.navigation != "perfect"
    return lidar_truth_setup(sensing.truth, sensing.map, sensing.fused, sensing.floor,
                             list(avoidance.world) if avoidance is not None else (),
                             NAV_CLOUD_SIGMA_M if estimated else (0.0, 0.0), scenario.world.seed)


def prepare_mission(scenario: Scenario, paths: list[str]) -> PreparedFlight:
    """A route of waypoints ([[route.waypoint]] or [route] file): the legs, their terrain and guidance."""
    route_cfg = scenario.route
    if scenario.obstacles.random_count:
        raise ConfigError("[obstacles] random_count (--random-count) places a field along one start-goal line, "
                          "not along a mission's legs: remove it, or give the obstacles as files or tables")
    points, home, source, notes = mission_points(scenario)
    _check_mission_points(points, source)
    v_default = speed_mps(route_cfg)
    mpc = mpc_config_from(scenario)
    make_solver(mpc.solver)
    basis_matrix(mpc.basis, mpc.n_steps, mpc.dt)
    params = _model_params(scenario)
    dem = read_dem(paths, voids=scenario.terrain.voids)
    for p in points:
        if not dem.contains_lonlat(p.lon, p.lat):
            w, s, e, n = dem.bounds_lonlat
            raise ConfigError(f"{p.label(source)} is off the terrain, which covers lat {s:.4f}…{n:.4f}, lon "
                              f"{w:.4f}…{e:.4f}: move it onto the terrain, or add the tile that holds it "
                              f"([terrain] dem)")
    frame = LocalFrame(points[0].lat, points[0].lon)
    ne = [tuple(float(c) for c in frame.to_local(p.lat, p.lon)) for p in points]
    inner = _inner_local_box(frame, dem)
    pad = 2.0 * scenario.terrain.spacing_m
    for p, (n, e) in zip(points, ne):
        if not (inner[0] + pad <= n <= inner[1] - pad and inner[2] + pad <= e <= inner[3] - pad):
            raise ConfigError(f"{p.label(source)} is on the edge of the terrain ({dem.describe()}): move it "
                              f"inside, or add the neighbouring tile")
    margin, spacing = scenario.terrain.margin_m, scenario.terrain.spacing_m
    ns, es = [n for n, _ in ne], [e for _, e in ne]
    n_range = (max(min(ns) - margin, inner[0]), min(max(ns) + margin, inner[1]))
    e_range = (max(min(es) - margin, inner[2]), min(max(es) + margin, inner[3]))
    nodes = ((n_range[1] - n_range[0]) / spacing + 1) * ((e_range[1] - e_range[0]) / spacing + 1)
    if nodes > MAX_TERRAIN_NODES:
        raise ConfigError(f"the mission's terrain grid would have {nodes:.3g} nodes (> {MAX_TERRAIN_NODES:.0e}): "
                          f"raise [terrain] spacing_m (--spacing-m, now {spacing:g} m), lower margin_m or bring the "
                          f"waypoints closer together")
    terrain = LocalTerrain.from_dem(dem, frame, n_range, e_range, spacing_m=spacing)
    notes += terrain_notes(terrain, spacing)
    sensing = _sensing(scenario, dem, terrain, frame, n_range, e_range, spacing)
    terrain, plan = sensing.map, sensing.plan
    ground = [float(terrain.elevation(n, e)) for n, e in ne]  # the map's: waypoint altitudes as the vehicle knows
    home_alt = float(home[2]) if home is not None else ground[0]
    agl = [None] + [_leg_agl(p, g, home_alt, route_cfg.agl_m, source) for p, g in zip(points[1:], ground[1:])]
    speeds = [None] + [p.speed_mps or v_default for p in points[1:]]
    course = [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in zip(ne[:-1], ne[1:])]
    legs = []
    for k in range(1, len(points)):  # leg k: waypoint k → k + 1 (numbered from 1)
        last = k == len(points) - 1
        turn = None if last else wrap_angle(course[k] - course[k - 1])
        capture = (route_cfg.capture_radius_m if last
                   else flyby_capture_m(speeds[k], speeds[k + 1], turn, route_cfg.capture_radius_m))
        length = math.hypot(ne[k][0] - ne[k - 1][0], ne[k][1] - ne[k - 1][1])
        if length <= capture:
            why = ("[route] capture_radius_m" if last or capture == route_cfg.capture_radius_m else
                   f"the fly-by distance of its {abs(math.degrees(turn)):.0f}° corner at "
                   f"{mps_to_kts(max(speeds[k], speeds[k + 1])):g} kts")
            fix = "lower capture_radius_m" if why.startswith("[route]") else "make that corner gentler or slower"
            raise ConfigError(f"leg {k} to {points[k].label(source)} is {length:.1f} m long, not longer than its "
                              f"capture distance {capture:.1f} m ({why}): move waypoint {k + 1} farther from "
                              f"waypoint {k}, or {fix}")
        route = Route(start_ne=ne[k - 1], goal_ne=ne[k], speed_mps=speeds[k], agl_m=agl[k], capture_radius_m=capture)
        legs.append(Leg(k, route, None if turn is None else math.degrees(turn)))
    frames = sorted({p.alt_ref for p in points[1:] if p.alt_ref in ("msl", "home")})
    if frames:
        home_text = (f"the plan's home altitude {home_alt:.1f} m MSL" if home is not None
                     else f"the terrain at waypoint 1, {home_alt:.1f} m MSL (the file gives no home altitude)")
        rules = {"msl": "msl: altitude − terrain", "home": f"home: {home_text} + altitude − terrain"}
        notes.append(f"route{source}: waypoint altitudes converted to heights above the terrain under each "
                     f"waypoint ({'; '.join(rules[f] for f in frames)}); the legs fly "
                     f"{', '.join(f'{leg.route.agl_m:.1f}' for leg in legs)} m AGL"
                     + ("; waypoint 1's altitude is not flown (the flight starts at leg 1's)"
                        if points[0].alt_ref is not None else ""))
    time_limit = scenario.sim.time_limit_s or sum(default_time_limit(leg.route) for leg in legs)
    settings = _settings(scenario, mpc, v_default, (points[0].lat, points[0].lon), (points[-1].lat, points[-1].lon),
                         paths, time_limit)
    settings["mission"] = {
        "source": str(resolve_route_file(scenario)) if route_cfg.file is not None else "[[route.waypoint]]",
        "legs": len(legs), "home_alt_m": home_alt if "home" in frames else None,
        "altitude_note": notes[-1] if frames else None,
        "waypoints": _waypoint_docs(points, ne, legs),
    }
    settings.update(_guidance_settings(scenario, notes))
    avoidance = build_obstacles(scenario, plan, frame, legs[0].route, mpc,
                                points=[(p.label(source), pt) for p, pt in zip(points, ne)], ground=sensing.truth)
    if avoidance is not None:
        notes += avoidance.import_notes
        settings["obstacles"] = _obstacle_settings(scenario, avoidance)
    from noe.obstacles import ObstacleAvoidance

    for leg in legs:
        leg.reference = build_reference(scenario, plan, frame, leg.route)
        leg.speed = _speed_adaptation(scenario, plan, leg.route, sensing.sight)
        if avoidance is not None:  # the same obstacles, guided toward this leg's goal at its speed and height
            leg.obstacles = (avoidance if leg.index == 1 else
                             ObstacleAvoidance(avoidance.world, plan, leg.route.goal_ne, leg.route.speed_mps,
                                               leg.route.agl_m, mpc.dt * mpc.update_steps, avoidance.cfg))
    truth = _truth_setup(scenario, sensing, avoidance, settings)
    first = legs[0]
    return PreparedFlight(scenario, terrain, frame, first.route, mpc, params, time_limit, settings, first.obstacles,
                          first.reference, first.speed, notes, legs=legs, waypoints=points, truth=truth)


def _waypoint_docs(points: list[MissionPoint], ne, legs: list[Leg]) -> list[dict]:
    """The route document's waypoints: position, and the leg ending at each (speed, AGL, capture, corner)."""
    docs = []
    for p, (n, e) in zip(points, ne):
        leg = legs[p.index - 2] if p.index > 1 else None
        docs.append({"index": p.index, "lat": p.lat, "lon": p.lon, "n": n, "e": e,
                     "speed_mps": leg.route.speed_mps if leg else None, "agl_m": leg.route.agl_m if leg else None,
                     "capture_m": leg.route.capture_radius_m if leg else None,
                     "turn_deg": leg.turn_deg if leg else None})
    return docs


def build_reference(scenario: Scenario, terrain, frame, route: Route):
    """The reference planner of [guidance]: the route line joined by a feasible turn ("route"), the
    thesis' line redrawn from the vehicle ("redraw"), or the spline search; optionally with the ψ
    reference pointed at a target (eq. 14)."""
    from noe.guidance.pointing import TargetPointingReference
    from noe.guidance.reference import RouteLineReference, StraightLineReference
    from noe.guidance.spline import SplineSearchReference

    g = scenario.guidance
    if g.lateral == "redraw":
        ref = StraightLineReference(terrain, route.goal_ne, route.speed_mps, route.agl_m)
    else:
        ref = RouteLineReference(terrain, route.start_ne, route.goal_ne, route.speed_mps, route.agl_m)
    if g.planner == "spline":
        ref = SplineSearchReference(terrain, route.goal_ne, route.speed_mps, route.agl_m, offsets_m=g.spline_offsets_m)
    if g.target is not None:
        target = tuple(float(c) for c in frame.to_local(*g.target))
        ref = TargetPointingReference(ref, target)
    return ref


def build_obstacles(scenario: Scenario, terrain, frame, route: Route, mpc: MPCConfig, points=None, ground=None):
    """The obstacle guidance of [obstacles] (None without obstacles); every bad input is a ConfigError.

    ``points``: [(label, (n, e)), …] no cylinder may stand on (a wire only at the first); default the
    route's start and goal.  ``ground``: the terrain the obstacles stand on (the truth, when it is not
    the map ``terrain`` the guidance plans on; default ``terrain``)."""
    from noe.obstacles import (
        AvoidanceConfig,
        Cylinder,
        ObstacleAvoidance,
        ObstacleSet,
        load_obstacle_file,
        obstacles_from_tables,
        place,
        plan_distance,
        random_obstacles,
    )

    o = scenario.obstacles
    if not o.any:
        return None
    cfg = AvoidanceConfig(lateral=o.avoid, sensor_range_m=o.sensor_range_m, lateral_margin_m=o.lateral_margin_m,
                          wire_margin_m=o.wire_margin_m, lead_m=o.lead_m if o.lead_m > 0 else None,
                          ref_shape=o.wire_reference)
    items = obstacles_from_tables(list(o.cylinder), list(o.wire), frame, terrain)
    notes = []
    base = Path(scenario.source).parent if scenario.source else Path.cwd()
    for f in o.files:
        path = Path(f).expanduser()
        path = path if path.is_absolute() else (base / path).resolve()
        found, report = load_obstacle_file(path, frame, terrain, outside=o.outside)
        items += found
        notes.append(report.describe() if report is not None else f"{path.name}: {plural(len(found), 'obstacle')}")
    if o.random_count:
        rng = np.random.default_rng(o.random_seed)
        field_ = random_obstacles(terrain, route.start_ne, route.goal_ne, o.random_count, rng, corridor_m=o.corridor_m)
        if len(field_) < o.random_count:
            notes.append(f"random field: placed {len(field_)} of the {o.random_count} obstacles asked for (the "
                         f"{o.corridor_m:g} m corridor has no room for more; widen --corridor-m)")
        items += field_
    world = place(items, terrain if ground is None else ground)
    start_h = float((terrain if ground is None else ground).elevation(*route.start_ne)) + route.agl_m
    points = points or [("start", route.start_ne), ("goal", route.goal_ne)]
    for ob in world:
        for i, (label, pt) in enumerate(points):
            d = float(plan_distance(ob, *pt))
            if isinstance(ob, Cylinder):
                if d < cfg.lateral_margin_m:
                    raise ConfigError(f"{ob.kind} {ob.name} is at the {label} position "
                                      f"({d + ob.radius_m:.1f} m from it, radius {ob.radius_m:g} m "
                                      f"+ margin {cfg.lateral_margin_m:g} m): move it or the {label}")
            elif (i == 0 and d <= cfg.wire_zone_m
                  and float(ob.plan_nearest(*pt)[1]) + cfg.wire_margin_m > start_h):
                raise ConfigError(f"{ob.kind} {ob.name} is at the start position ({d:.1f} m from it, above the start "
                                  f"altitude): move it or the start")
    av = ObstacleAvoidance(ObstacleSet(world), terrain, route.goal_ne, route.speed_mps, route.agl_m,
                           mpc.dt * mpc.update_steps, cfg)
    av.import_notes = notes
    return av


def world_settings(scenario: Scenario) -> dict:
    """The ``[world]`` block of summary settings (what was flown in, for a re-run with the same seed)."""
    w = scenario.world
    return {"preset": w.preset, "seed": w.seed, "mean_wind_mps": w.mean_wind_mps, "wind_from_deg": w.wind_from_deg,
            "truth_spread": w.truth_spread, "navigation": w.navigation,
            "gnss_outages": [list(p) for p in w.gnss_outages], "calm": w.is_calm}


def _model_params(scenario: Scenario) -> HelicopterParams:
    """The MPC's model: the generic default, or the AH-1S's identified one with the jsbsim plant (docs/jsbsim.md);
    with ``[mpc] model_heave`` in a world preset other than calm, the default with the presets' rotor heave
    damping (``k_w`` = :attr:`noe.world.truth.RotorAero.thrust_per_mps`; in calm the vehicle is the model)."""
    if scenario.sim.plant.startswith("jsbsim:"):
        from noe.world.jsbsim_plant import mpc_params

        return mpc_params(scenario.sim)
    if scenario.mpc.model_heave and scenario.world.preset != "calm":
        from noe.world.truth import RotorAero

        return HelicopterParams(k_w=RotorAero().thrust_per_mps)
    return HelicopterParams()


def build_world(prepared: PreparedFlight):
    """(truth plant, navigation) of ``[world]``, fresh for one flight: (None, None) in the thesis' calm world
    (the loop's own plant and the true state: today's flights bit for bit).  The plant is a
    :class:`noe.world.TruthPlant` over the preset's atmosphere and truth vehicle
    (:func:`noe.world.world_preset`), the navigation a :class:`noe.world.navigation.Navigation`
    (sensors + error-state KF; perfect in calm unless ``navigation = "estimated"``)."""
    w = prepared.scenario.world
    if prepared.scenario.sim.plant.startswith("jsbsim:"):
        if not w.is_calm or prepared.truth is not None:
            raise ConfigError("[sim] plant = \"jsbsim:ah1s\" flies JSBSim's own vehicle in still air over the map: "
                              "use [world] preset = \"calm\" and no truth terrain with it")
        from noe.world.jsbsim_plant import JSBSimTurbulence, make_jsbsim_plant

        sim = prepared.scenario.sim
        return make_jsbsim_plant(prepared, aircraft=sim.plant.split(":", 1)[1], seed=w.seed,
                                 turbulence=JSBSimTurbulence.preset(sim.jsbsim_turbulence)), None
    if w.is_calm:
        return None, None
    from noe.world import TruthPlant, world_preset
    from noe.world.navigation import Navigation

    dt = prepared.mpc.dt
    met = prepared.truth.terrain if prepared.truth is not None else prepared.terrain  # the terrain flown over
    atm, kw = world_preset(w.preset, w.seed, prepared.params, dt=dt, terrain=met,
                           mean_wind_mps=w.mean_wind_mps, wind_from_deg=w.wind_from_deg, spread=w.truth_spread)
    plant = TruthPlant(dt=dt, atmosphere=atm, **kw)
    mode = w.navigation if w.navigation != "preset" else ("perfect" if w.preset == "calm" else "estimated")
    if mode == "perfect":
        return plant, Navigation(met, dt, perfect=True, params=prepared.params)
    preset = w.preset if w.preset != "calm" else "light"  # the filter's wind walk of the gentlest wind
    if prepared.truth is not None:  # the radar altimeter ranges to the truth; the filter's map is the map
        from noe.world.estimator import FilterConfig
        from noe.world.navigation import PRESETS
        from noe.world.sensors import SensorSuite

        sensors = SensorSuite.default(met, w.seed, gnss_outages=list(w.gnss_outages))
        return plant, Navigation(prepared.terrain, dt, sensors=sensors,
                                 config=FilterConfig.from_sensors(sensors, **PRESETS[preset]),
                                 params=prepared.params, seed=w.seed)
    nav = Navigation.from_preset(preset, w.seed, prepared.terrain, dt, params=prepared.params,
                                 gnss_outages=list(w.gnss_outages))
    return plant, nav


def fly(prepared: PreparedFlight, progress=None) -> RunResult:
    """Fly a prepared flight; the result always carries a named status.  The MPC flies under the
    supervisor (:mod:`noe.control.supervisor`) unless the scenario says ``[sim] supervisor = false``.
    A mission flies its legs one after another (:func:`fly_mission`)."""
    if prepared.legs:
        return fly_mission(prepared, progress)
    plant, navigation = build_world(prepared)
    return run_closed_loop(
        prepared.terrain, prepared.route, prepared.mpc, prepared.params,
        frame=prepared.frame, time_limit_s=prepared.time_limit_s, settings=prepared.settings, progress=progress,
        reference=prepared.reference, obstacles=prepared.obstacles, supervise=prepared.scenario.sim.supervisor,
        speed=prepared.speed, plant=plant, navigation=navigation, truth=prepared.truth,
        entry=prepared.scenario.sim.entry, plant_start=prepared.scenario.world.truth_start,
    )


def fly_mission(prepared: PreparedFlight, progress=None) -> RunResult:
    """Fly a mission's legs in order, each from the previous leg's final state, into one RunResult
    (:func:`noe.sim.legs.join_legs`); it stops at the first leg that does not reach its waypoint.  Each leg
    has the default time limit of its own route, or what is left of [sim] time_limit_s when that is set."""
    from noe.sim.legs import join_legs

    legs, sc = prepared.legs, prepared.scenario
    plant, navigation = build_world(prepared)  # one truth vehicle and atmosphere for the whole mission
    total = sum(leg.route.length_m for leg in legs)
    results, x0, elapsed, done = [], None, 0.0, 0.0
    for leg in legs:
        limit = (max(sc.sim.time_limit_s - elapsed, prepared.mpc.dt) if sc.sim.time_limit_s
                 else default_time_limit(leg.route))
        report = None if progress is None else (
            lambda f, d=done, length=leg.route.length_m: progress((d + f * length) / total))
        r = run_closed_loop(prepared.terrain, leg.route, prepared.mpc, prepared.params, x0=x0, frame=prepared.frame,
                            time_limit_s=limit, settings=prepared.settings, progress=report,
                            reference=leg.reference, obstacles=leg.obstacles, supervise=sc.sim.supervisor,
                            speed=leg.speed, plant=plant, navigation=navigation, entry=sc.sim.entry,
                            plant_start=sc.world.truth_start, truth=prepared.truth,
                            continue_sensing=leg.index > 1)  # the fused map carries what earlier legs saw
        results.append(r)
        if not r.status.ok:
            break
        x0, elapsed, done = r.x[-1].copy(), elapsed + float(r.t[-1]), done + leg.route.length_m
    sensed = {id(ob) for leg in legs if leg.obstacles is not None for ob in leg.obstacles.known}
    wps = prepared.settings["mission"]["waypoints"]
    route = {"start_ne": [wps[0]["n"], wps[0]["e"]], "goal_ne": [wps[-1]["n"], wps[-1]["e"]],
             "capture_radius_m": sc.route.capture_radius_m, "agl_m": legs[0].route.agl_m,
             "speed_mps": legs[0].route.speed_mps, "length_m": total, "waypoints": wps}
    joined = join_legs(results, n_legs=len(legs), waypoints_latlon=[(w["lat"], w["lon"]) for w in wps],
                       route=route, settings=prepared.settings,
                       obstacles_sensed=len(sensed) if any(leg.obstacles is not None for leg in legs) else None)
    if prepared.truth is not None:  # over the whole mission, against each sample's leg AGL
        from noe.sim.closed_loop import truth_summary

        agl = np.concatenate([np.full(len(r.t) - (i < len(results) - 1), float(r.route["agl_m"]))
                              for i, r in enumerate(results)])
        plan_map = prepared.truth.map if prepared.truth.map is not None else prepared.terrain
        joined.summary["truth"] = truth_summary(joined, prepared.truth, plan_map, agl)
    return joined


def _span(values, fmt="{:g}") -> str:
    lo, hi = min(values), max(values)
    return fmt.format(lo) if abs(hi - lo) < 1e-9 else f"{fmt.format(lo)}–{fmt.format(hi)}"


def estimate(prepared: PreparedFlight) -> str:
    """One line saying how long the flight is expected to take, simulated and on this machine."""
    r, m = prepared.route, prepared.mpc
    legs = getattr(prepared, "legs", None) or []  # duck-typed callers pass only route and mpc
    sim_s = sum(leg.route.length_m / leg.route.speed_mps for leg in legs) or r.length_m / r.speed_mps
    updates = sim_s / (m.dt * m.update_steps)
    per_update = COMPUTE_S_PER_UPDATE * (m.n_steps / 201) * max(m.basis.n_basis, 5) / 5
    wall = updates * per_update
    scenario = getattr(prepared, "scenario", None)
    if scenario is not None and not scenario.world.is_calm:
        wall += sim_s / m.dt * COMPUTE_S_PER_WORLD_STEP
    text = (f"expect ≈ {sim_s:.0f} s of flight ({updates:.0f} MPC updates; time limit {prepared.time_limit_s:.0f} s), "
            f"≈ {wall:.0f} s of computing")
    return text + (" — a long run; the progress bar shows the remaining time" if wall > 60 else "")


def describe(prepared: PreparedFlight) -> str:
    """One line saying what will be flown."""
    r = prepared.route
    text = (
        f"{prepared.scenario.name}: {r.length_m:.0f} m at {mps_to_kts(r.speed_mps):g} kts, "
        f"{r.agl_m:g} m AGL, {prepared.mpc.basis.label()} MPC via {prepared.mpc.solver}"
    )
    if getattr(prepared, "legs", None):
        routes = [leg.route for leg in prepared.legs]
        text = (f"{prepared.scenario.name}: mission of {plural(len(routes), 'leg')} through "
                f"{len(prepared.waypoints)} waypoints, {sum(x.length_m for x in routes):.0f} m at "
                f"{_span([mps_to_kts(x.speed_mps) for x in routes], '{:.3g}')} kts, "
                f"{_span([x.agl_m for x in routes], '{:.3g}')} m AGL, {prepared.mpc.basis.label()} MPC via "
                f"{prepared.mpc.solver}")
    if prepared.obstacles is not None:
        w = prepared.obstacles.world
        text += (f", {plural(len(w.cylinders), 'cylinder')} + {plural(len(w.wires), 'wire')} "
                 f"({prepared.obstacles.cfg.lateral} go-around)")
    return text

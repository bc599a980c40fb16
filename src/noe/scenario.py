"""Scenarios: a TOML file (or CLI flags) → terrain, route and controller settings.

Schema (every key optional except where noted; unknown keys are errors)::

    [terrain]
    dem = ["path/to/n46.dt0", ...]   # relative to the scenario file; "embedded:jacksboro"
                                     # is the real 3″ DEM that matplotlib ships (the default),
                                     # "embedded:mt_adams" the thesis' DTED0 tiles w122/n45+n46
    spacing_m = 25.0                 # local grid spacing
    voids = "fill"                   # or "refuse"
    margin_m = 600.0                 # terrain kept around the route's bounding box
                                     # map ≠ truth (issue 13; docs/terrain-truth.md), all off by default:
    truth_dem = "n00_e006.dt1"       # a finer DEM of the same place: the truth (dem stays the map)
    map_reduce = 1                   # N > 1: dem is the truth, the map is it block-averaged by N (10: 3″ → 30″)
    map_error = "none"               # or "dted0" | "dted1" | "srtm": truth = map + that seeded error ([world] seed)
    lidar = false                    # a forward scanning LIDAR on the truth, fused into the map the MPC plans on
    floor_sigma_k = 0.0              # with the LIDAR: the MPC floor is the fused map + k·σ over seen cells
    sight_sigma_k = 2.0              # with the LIDAR: slow to climb k·σ_prior within the seen distance (0: off)

    [route]                          # start and goal, or waypoints, or a route file (one of the three)
    start = { lat = 46.17, lon = -121.52 }
    goal = { lat = 46.14, lon = -121.52 }
    agl_m = 6.0                      # defaults of every leg of a mission
    speed_kts = 10.0
    capture_radius_m = 10.0          # the final goal's; a mission's corners are flown by (docs/missions.md)
    file = "mission.plan"            # a mission from a route file (QGC .plan, GeoJSON or KML LineString,
                                     # noe.formats.read_route), relative to this file; --route FILE
    [[route.waypoint]]               # a mission written here: lat, lon, and optionally the speed_kts and
    lat = 46.19                      # agl_m of the leg that ENDS at this waypoint (default: [route]'s)
    lon = -121.49

    [mpc]
    horizon_s = 10.0
    update_period_s = 0.5            # N_U = update_period_s × control_rate_hz
    basis = "laguerre"               # see noe.control.basis.FAMILIES
    n_basis = 5
    laguerre_pole = 0.97
    solver = "daqp"
    cost_form = "deviation"          # or "absolute" (thesis eq. 97)
    floor_form = "predicted"         # or "reference" (thesis eq. 98)
    floor_margin_m = 0.0
    tfta = 10.0                      # Q_h / Q_n (thesis τ)
    q_weights = [1, 1, 10, 10]       # [n, e, h, ψ]; overrides tfta when given
    r_weights = [0.1, 0.01, 0.01, 0.1]
    state_constraints = "hard"       # or "soft"; slack_weight = 1e6
    inner_loop = "sas"               # or "off": the thesis' open-loop plan
    basis_scaling = "orthonormal"    # or "none": the thesis' basis as sampled
    nominal = "shifted"              # or "stabilised"; trust_region = 0.0
    disturbance = "estimate"         # or "estimate+moment" (and a body moment) or "off": none (the thesis)
    prediction = "compiled"          # or "reference"; prune, shift_warm_start, simple_bounds = true
    command_delay_s = 0.0            # the actuators' transport delay the MPC compensates (noe.control.delay;
                                     # the presets' truth has 0.05 s: opt-in, docs/architecture.md)
    thrust_rate_limit = 0.0          # m/s³ the applied main-rotor thrust may change per s (0: none; the
                                     # presets' rotor: 19.6; opt-in, docs/architecture.md)
    model_heave = false              # true: outside calm the model's rotor loses thrust in a climb as the
                                     # presets' does (HelicopterParams.k_w; opt-in, docs/architecture.md)
                                     # (every key is an MPCConfig field: noe.control.mpc documents them)

    [sim]
    control_rate_hz = 20.0
    time_limit_s = 0                 # 0: 3 × nominal flight time + 60 s
    plant = "model"                  # the truth plant: "model" (the MPC's own, or [world]'s TruthPlant)
                                     # or "jsbsim:ah1s" (JSBSim's AH-1S under a SAS; pip install '.[jsbsim]')
    jsbsim_turbulence = "off"        # or "light" | "moderate" | "severe": JSBSim's own MIL-spec turbulence
    jsbsim_model = "identified"      # or "generic": the MPC's model with the jsbsim plant (docs/jsbsim.md)
    entry = "level"                  # or "on_path": start trimmed along the route's initial slope
                                     # (W20 15/30/45 kt; jsbsim plant only, seeded by [world] seed)
    supervisor = true                # a failed MPC update re-linearises, then a climb-away backup
                                     # flies until the MPC recovers (noe.control.supervisor);
                                     # false: the flight ends there (the thesis' loop)

    [guidance]
    planner = "line"                 # or "spline" (thesis §3.2 spline search)
    lateral = "route"                # the route line joined by a feasible turn, or "redraw": the
                                     # thesis' line redrawn from the vehicle at every update
    speed_adaptation = true          # slow down ahead of climbs/descents steeper than the rates below
                                     # allow at speed, restore after (noe.guidance.speed)
    climb_rate_mps = 10.0            # vertical speed asked of the vehicle, up and down (m/s)
    descent_rate_mps = 8.0
    spline_offsets_m = [50, 100, 200, 400]
    target = { lat = …, lon = … }    # ψ reference pointed at a target (eq. 14); default: along the path

    [obstacles]                      # thesis ch. 6; no obstacles unless some are given
    avoid = "bounds"                 # go-around method: "bounds" (§6.2) or "waypoint" (§6.3)
                                     # (alias: lateral)
    sensor_range_m = 150.0
    lateral_margin_m = 5.0           # safe radius = cylinder radius + this
    wire_margin_m = 5.0              # altitude floor = wire + this
    lead_m = 0.0                     # 0: derived from speed and climb capability (noe.obstacles.avoidance)
    wire_reference = "ramp"          # or "step": the thesis' jump of the altitude reference at the lead
    files = ["powerlines.geojson"]   # GeoJSON (RFC 7946, OSM exports) or TOML, relative to this file
    outside = "clip"                 # features beyond the terrain: "clip" wires to it and drop the
                                     # cylinders beyond (each counted), "drop" whole features, "error"
    random_count = 0                 # seeded random field along the route (noe.obstacles.random)
    random_seed = 0
    corridor_m = 200.0
    [[obstacles.cylinder]]           # lat, lon, radius_m, height_m (kind, name)
    [[obstacles.wire]]               # points = [[lat, lon], …], heights_m = [...] or height_m, sag_m

    [world]                          # the world flown in (noe.world; docs/world.md, docs/navigation.md)
    preset = "calm"                  # calm: still air, the model's vehicle, the true state (the thesis'
                                     # world); light | moderate | severe: MIL-F-8785C W20 = 15 / 30 / 45 kt
                                     # sheared wind + Dryden turbulence, a ±10 % truth vehicle with rotor
                                     # airspeed effects, actuator lags/rate limits/delay, sensors + EKF
    seed = 0                         # wind direction, turbulence, truth vehicle and sensor noise
    mean_wind_mps = 5.0              # optional: another mean wind at 20 ft under the preset's turbulence
    wind_from_deg = 270.0            # optional: where it blows from (default drawn from the seed)
    truth_spread = 0.1               # optional: the truth vehicle's ± share (0: the model's parameters)
    navigation = "preset"            # or "perfect" (the controller reads the truth) / "estimated"
    gnss_outages = [[60.0, 70.0]]    # GNSS off over these times (s): dead reckoning + radar altimeter
    truth_start = "own_trim"         # the truth vehicle starts in its own trim, its offset estimate settled
                                     # (a segment flown mid-mission); "model_trim": in the model's trim

Every number that scales the work of a flight has a range (:data:`LIMITS`, the
command-line flag of the same name checks the same range); a value outside is
refused with its name, its range and why the range is there.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from noe.control.disturbance import DISTURBANCE_FORMS
from noe.control.mpc import MPCConfig
from noe.errors import ConfigError
from noe.sim.closed_loop import ENTRY_FORMS, PLANT_STARTS
from noe.units import kts_to_mps

EMBEDDED_DEM = "embedded:jacksboro"
MAX_SPEED_KTS = 150.0
"""Nominal speeds above this are refused as absurd for this vehicle (its drag-limited top speed is lower)."""


@dataclass(frozen=True)
class TerrainSection:
    dem: tuple[str, ...] = (EMBEDDED_DEM,)
    spacing_m: float = 25.0
    voids: str = "fill"
    margin_m: float = 600.0
    truth_dem: str | None = None  # a finer DEM of the same place: the truth (relative to the scenario file)
    map_reduce: int = 1  # > 1: the map is dem reduced by this factor, the truth dem itself
    map_error: str = "none"  # truth = map + this product's seeded error field (noe.terrain.truth)
    lidar: bool = False  # scanning LIDAR on the truth → fused map the MPC plans on
    floor_sigma_k: float = 0.0  # MPC floor = fused map + k·σ over seen cells (with the LIDAR; docs/terrain-truth.md)
    sight_sigma_k: float = 2.0  # speed vs sight: climb k·σ_prior within the seen distance (with the LIDAR; 0: off)

    @property
    def has_truth(self) -> bool:
        """True when the terrain met differs from the map or is sensed (issue 13): off in today's flights."""
        return self.truth_dem is not None or self.map_reduce > 1 or self.map_error != "none" or self.lidar


@dataclass(frozen=True)
class WaypointSpec:
    """One [[route.waypoint]]: lat/lon (deg); speed (kts) and height above ground (m) of the leg that ends
    here (None: the [route] defaults)."""

    lat: float
    lon: float
    speed_kts: float | None = None
    agl_m: float | None = None


@dataclass(frozen=True)
class RouteSection:
    start: tuple[float, float] | None = None  # (lat, lon) deg
    goal: tuple[float, float] | None = None
    agl_m: float = 6.0
    speed_kts: float = 10.0
    capture_radius_m: float = 10.0
    file: str | None = None  # a route file (noe.formats.read_route), relative to the scenario file
    waypoint: tuple[WaypointSpec, ...] = ()

    @property
    def is_mission(self) -> bool:
        """True when the route is given as waypoints or a route file (flown leg by leg)."""
        return bool(self.waypoint) or self.file is not None


_MPC = MPCConfig()  # the defaults of every [mpc] key that is an MPCConfig field


@dataclass(frozen=True)
class MPCSection:
    """[mpc]: MPCConfig's fields (defaults from it), with the horizon's timing and basis in TOML terms."""

    horizon_s: float = _MPC.horizon_s
    update_period_s: float = _MPC.dt * _MPC.update_steps  # → MPCConfig.update_steps with [sim] control_rate_hz
    basis: str = _MPC.basis.family
    n_basis: int = _MPC.basis.n_basis
    laguerre_pole: float = _MPC.basis.pole
    solver: str = _MPC.solver
    cost_form: str = _MPC.cost_form.value
    floor_form: str = _MPC.floor_form.value
    floor_margin_m: float = _MPC.floor_margin_m
    tfta: float = _MPC.q_weights[2] / _MPC.q_weights[0]  # Q_h / Q_n, thesis τ
    q_weights: tuple[float, ...] | None = None
    r_weights: tuple[float, ...] = _MPC.r_weights
    state_constraints: str = _MPC.state_constraints
    slack_weight: float = _MPC.slack_weight
    basis_scaling: str = _MPC.basis_scaling
    inner_loop: str = _MPC.inner_loop
    nominal: str = _MPC.nominal
    disturbance: str = _MPC.disturbance
    trust_region: float = _MPC.trust_region
    prediction: str = _MPC.prediction
    prune: bool = _MPC.prune
    shift_warm_start: bool = _MPC.shift_warm_start
    simple_bounds: bool = _MPC.simple_bounds
    command_delay_s: float = 0.0  # → MPCConfig.command_delay_steps (noe.mission.command_delay_steps)
    thrust_rate_limit: float = _MPC.thrust_rate_limit  # m/s³ (0: none); opt-in, docs/architecture.md
    model_heave: bool = False  # the prediction model gets the presets' rotor heave damping (noe.mission)


@dataclass(frozen=True)
class SimSection:
    control_rate_hz: float = 20.0
    time_limit_s: float = 0.0
    supervisor: bool = True  # noe.control.supervisor.Supervisor around the MPC
    plant: str = "model"  # "model" or "jsbsim:ah1s" (noe.world.jsbsim_plant)
    jsbsim_turbulence: str = "off"  # JSBSim's MIL-spec turbulence with the jsbsim plant (docs/jsbsim.md)
    jsbsim_model: str = "identified"  # the MPC's model with the jsbsim plant: the AH-1S's or the generic default
    entry: str = "level"  # or "on_path": start trimmed along the reference's initial slope (noe.sim.ENTRY_FORMS)


@dataclass(frozen=True)
class GuidanceSection:
    planner: str = "line"
    lateral: str = "route"
    speed_adaptation: bool = True  # noe.guidance.speed.SpeedAdaptation
    climb_rate_mps: float = 10.0
    descent_rate_mps: float = 8.0
    spline_offsets_m: tuple[float, ...] = (50.0, 100.0, 200.0, 400.0)
    target: tuple[float, float] | None = None  # (lat, lon) deg


@dataclass(frozen=True)
class ObstaclesSection:
    avoid: str = "bounds"
    sensor_range_m: float = 150.0
    lateral_margin_m: float = 5.0
    wire_margin_m: float = 5.0
    lead_m: float = 0.0
    wire_reference: str = "ramp"
    files: tuple[str, ...] = ()
    outside: str = "clip"
    random_count: int = 0
    random_seed: int = 0
    corridor_m: float = 200.0
    cylinder: tuple = ()  # tables, checked when the flight is prepared (noe.obstacles.io)
    wire: tuple = ()

    @property
    def any(self) -> bool:
        """True when the scenario has obstacles of any source."""
        return bool(self.files or self.cylinder or self.wire or self.random_count)


@dataclass(frozen=True)
class WorldSection:
    preset: str = "calm"
    seed: int = 0
    mean_wind_mps: float | None = None  # None: the preset's W20
    wind_from_deg: float | None = None  # None: drawn from the seed
    truth_spread: float | None = None  # None: the preset's (±10 %; none in calm)
    navigation: str = "preset"  # "preset": perfect in calm, estimated otherwise
    gnss_outages: tuple = ()  # ((t0, t1), ...) s
    truth_start: str = "own_trim"  # or "model_trim": the truth vehicle out of trim at t = 0 (noe.sim.PLANT_STARTS)

    @property
    def is_calm(self) -> bool:
        """True when the world is the thesis' (no wind, the model's vehicle, the true state): today's flight."""
        return (self.preset == "calm" and self.mean_wind_mps in (None, 0.0) and not self.truth_spread
                and self.navigation in ("preset", "perfect"))


@dataclass(frozen=True)
class Scenario:
    """A whole flight description; ``source`` is the file it came from (for relative paths)."""

    terrain: TerrainSection = field(default_factory=TerrainSection)
    route: RouteSection = field(default_factory=RouteSection)
    mpc: MPCSection = field(default_factory=MPCSection)
    sim: SimSection = field(default_factory=SimSection)
    guidance: GuidanceSection = field(default_factory=GuidanceSection)
    obstacles: ObstaclesSection = field(default_factory=ObstaclesSection)
    world: WorldSection = field(default_factory=WorldSection)
    name: str = "flight"
    source: str | None = None

    def to_dict(self) -> dict:
        """Plain-data view (for summary.json)."""
        return asdict(self)


KEY_ALIASES = {("obstacles", "lateral"): "avoid"}
"""Older or alternative key names accepted in TOML: (section, alias) → key."""

LIMITS = {
    # (section, key): (low, high, unit, why) — inclusive; every flight and flag is checked against these
    ("terrain", "spacing_m"): (2.0, 1000.0, "m", "the local grid's node count grows as 1/spacing²"),
    ("terrain", "margin_m"): (0.0, 20_000.0, "m", "terrain kept around the route's box"),
    ("terrain", "map_reduce"): (1, 100, "", "the map's post spacing in posts of the truth DEM (1: no reduction)"),
    ("terrain", "floor_sigma_k"): (0.0, 5.0, "", "σ of the fused map's uncertainty added to the MPC floor"),
    ("terrain", "sight_sigma_k"): (0.0, 10.0, "", "σ of the map's error the vehicle must climb within sight"),
    ("route", "agl_m"): (0.5, 500.0, "m", "a nap-of-the-earth height above ground"),
    ("route", "capture_radius_m"): (0.5, 1000.0, "m", "distance at which the goal counts as reached"),
    ("mpc", "horizon_s"): (1.0, 30.0, "s", "work per update grows with the horizon's steps"),
    ("mpc", "update_period_s"): (0.01, 5.0, "s", "time between MPC updates"),
    ("mpc", "laguerre_pole"): (0.0, 0.9999, "", "a Laguerre pole inside the unit circle"),
    ("mpc", "floor_margin_m"): (0.0, 100.0, "m", "extra clearance above the terrain floor"),
    ("mpc", "tfta"): (1e-6, 1e6, "", "a positive weight ratio"),
    ("mpc", "slack_weight"): (1e-3, 1e12, "", "cost per m and m² of slack"),
    ("mpc", "trust_region"): (0.0, 1.0, "", "a share of each control's range"),
    ("mpc", "command_delay_s"): (0.0, 1.0, "s", "the actuators' transport delay, a whole number of control periods"),
    ("mpc", "thrust_rate_limit"): (0.0, 1000.0, "m/s³", "the main rotor's thrust rate limit (0: none)"),
    ("sim", "control_rate_hz"): (5.0, 200.0, "Hz", "plant steps and prediction steps grow with the rate"),
    ("sim", "time_limit_s"): (0.0, 86_400.0, "s", "0 means 3 × the nominal flight time + 60 s"),
    ("guidance", "climb_rate_mps"): (0.5, 50.0, "m/s", "vertical speed the speed adaptation allows"),
    ("guidance", "descent_rate_mps"): (0.5, 50.0, "m/s", "vertical speed the speed adaptation allows"),
    ("world", "seed"): (0, 2**31 - 1, "", "a non-negative integer seed"),
    ("world", "mean_wind_mps"): (0.0, 40.0, "m/s", "mean wind at 20 ft"),
    ("world", "wind_from_deg"): (0.0, 360.0, "°", "direction the wind blows from, clockwise from north"),
    ("world", "truth_spread"): (0.0, 0.5, "", "the truth vehicle's ± share around the model's parameters"),
    ("obstacles", "sensor_range_m"): (10.0, 2000.0, "m", "range of the obstacle sensor"),
    ("obstacles", "lateral_margin_m"): (0.0, 200.0, "m", "clearance kept around cylinders"),
    ("obstacles", "wire_margin_m"): (0.0, 200.0, "m", "clearance kept above wires"),
    ("obstacles", "lead_m"): (0.0, 5000.0, "m", "0 derives the lead from speed and climb capability"),
    ("obstacles", "random_count"): (0, 2000, "", "obstacles placed one by one in the corridor"),
    ("obstacles", "corridor_m"): (1.0, 10_000.0, "m", "width of the random field"),
}
WAYPOINT_LIMITS = {
    # key of a [[route.waypoint]] (or of a route file's waypoint): (low, high, unit, why) — inclusive
    "speed_kts": (1.0, MAX_SPEED_KTS, "kts", "a leg's nominal speed; slower is a hover, which noe does not fly"),
    "agl_m": LIMITS[("route", "agl_m")][:3] + ("a leg's nap-of-the-earth height above ground",),
}
MAX_PREDICTION_STEPS = 2000
"""horizon_s × control_rate_hz above this is refused: each update rolls out and differentiates every step."""

FLAGS = {("terrain", "spacing_m"): "--spacing-m", ("terrain", "margin_m"): "--margin-m",
         ("terrain", "map_error"): "--map-error", ("terrain", "truth_dem"): "--truth-dem",
         ("route", "agl_m"): "--agl-m", ("mpc", "horizon_s"): "--horizon-s",
         ("obstacles", "random_count"): "--random-count", ("obstacles", "corridor_m"): "--corridor-m",
         ("sim", "jsbsim_turbulence"): "--jsbsim-turbulence", ("sim", "entry"): "--entry"}
"""Command-line flag of a key, named in range errors beside the TOML key."""

CHOICES = {("terrain", "voids"): ("fill", "refuse"), ("terrain", "map_error"): ("none", "dted0", "dted1", "srtm"),
           ("mpc", "cost_form"): ("deviation", "absolute"),
           ("mpc", "floor_form"): ("predicted", "reference"), ("guidance", "planner"): ("line", "spline"),
           ("guidance", "lateral"): ("route", "redraw"),
           ("mpc", "state_constraints"): ("hard", "soft"), ("mpc", "nominal"): ("shifted", "stabilised"),
           ("mpc", "prediction"): ("compiled", "reference"), ("mpc", "inner_loop"): ("off", "sas"),
           ("mpc", "basis_scaling"): ("orthonormal", "none"), ("mpc", "disturbance"): DISTURBANCE_FORMS,
           ("obstacles", "avoid"): ("bounds", "waypoint"), ("obstacles", "wire_reference"): ("ramp", "step"),
           ("obstacles", "outside"): ("clip", "drop", "error"),
           ("world", "preset"): ("calm", "light", "moderate", "severe"),
           ("world", "navigation"): ("preset", "perfect", "estimated"), ("world", "truth_start"): PLANT_STARTS,
           ("sim", "plant"): ("model", "jsbsim:ah1s"),
           ("sim", "jsbsim_turbulence"): ("off", "light", "moderate", "severe"),
           ("sim", "jsbsim_model"): ("identified", "generic"),
           ("sim", "entry"): ENTRY_FORMS}
"""Keys that take one of a few words."""


def _key_name(section: str, key: str) -> str:
    flag = FLAGS.get((section, key))
    return f"[{section}] {key}" + (f" ({flag})" if flag else "")


def check_settings(scenario: "Scenario") -> None:
    """ConfigError naming the first key outside its range (:data:`LIMITS`) or its choices (:data:`CHOICES`)."""
    for (section, key), (lo, hi, unit, why) in LIMITS.items():
        v = getattr(getattr(scenario, section), key)
        if v is None:  # an optional key not given
            continue
        if not (lo <= v <= hi):
            raise ConfigError(f"{_key_name(section, key)} = {v:g} is out of range [{lo:g}, {hi:g}]"
                              f"{' ' + unit if unit else ''} ({why})")
    for (section, key), allowed in CHOICES.items():
        v = getattr(getattr(scenario, section), key)
        if v not in allowed:
            raise ConfigError(f"{_key_name(section, key)} must be one of {', '.join(map(repr, allowed))}, got {v!r}")
    check_route_source(scenario.route)
    check_truth(scenario)
    if scenario.sim.jsbsim_turbulence != "off" and not scenario.sim.plant.startswith("jsbsim:"):
        raise ConfigError(f"[sim] jsbsim_turbulence = {scenario.sim.jsbsim_turbulence!r} is JSBSim's own turbulence: "
                          f"it needs [sim] plant = \"jsbsim:ah1s\" (--plant); for turbulence on the model plant use "
                          f"[world] preset (--world)")
    for i, wp in enumerate(scenario.route.waypoint, start=1):
        for key in WAYPOINT_LIMITS:
            check_waypoint_value(key, getattr(wp, key), f"[[route.waypoint]] {i} ({wp.lat:g}, {wp.lon:g})")
    steps = scenario.mpc.horizon_s * scenario.sim.control_rate_hz
    if steps > MAX_PREDICTION_STEPS:
        raise ConfigError(f"[mpc] horizon_s × [sim] control_rate_hz = {steps:g} prediction steps exceeds "
                          f"{MAX_PREDICTION_STEPS}: shorten the horizon or lower the control rate")


def check_truth(scenario: "Scenario") -> None:
    """ConfigError when the truth is given twice (truth_dem, map_reduce, map_error: one of them) or with a mission."""
    t = scenario.terrain
    given = [name for name, there in ((_key_name("terrain", "truth_dem"), t.truth_dem is not None),
                                      ("[terrain] map_reduce", t.map_reduce > 1),
                                      (_key_name("terrain", "map_error"), t.map_error != "none")) if there]
    if len(given) > 1:
        raise ConfigError(f"the truth terrain is given twice, by {' and by '.join(given)}: keep one of them")


def check_waypoint_value(key: str, value: float | None, where: str) -> None:
    """ConfigError when a waypoint's ``key`` (speed_kts, agl_m) is outside :data:`WAYPOINT_LIMITS`; None passes."""
    if value is None:
        return
    lo, hi, unit, why = WAYPOINT_LIMITS[key]
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(f"{where}: {key} = {value:g} is out of range [{lo:g}, {hi:g}] {unit} ({why})")


def check_route_source(route: RouteSection) -> None:
    """ConfigError when the route is given twice (start/goal, waypoints, a file: one of them)."""
    given = [name for name, there in (("[route] start/goal", route.start is not None or route.goal is not None),
                                      ("[[route.waypoint]] tables", bool(route.waypoint)),
                                      ("the route file ([route] file or --route)", route.file is not None)) if there]
    if len(given) > 1:
        fix = ("remove [route] start and goal (the mission's first and last waypoints are its start and goal)"
               if given[0] == "[route] start/goal" else "keep one of them")
        raise ConfigError(f"the route is given twice, by {' and by '.join(given)}: {fix}")


SECTIONS = {"terrain": TerrainSection, "route": RouteSection, "mpc": MPCSection, "sim": SimSection,
            "guidance": GuidanceSection, "obstacles": ObstaclesSection, "world": WorldSection}


def _latlon(value, where: str) -> tuple[float, float]:
    if isinstance(value, dict):
        unknown = set(value) - {"lat", "lon"}
        if unknown or not {"lat", "lon"} <= set(value):
            raise ConfigError(f"{where} must be {{lat = …, lon = …}}, got keys {sorted(value)}")
        lat, lon = value["lat"], value["lon"]
    elif isinstance(value, (list, tuple)) and len(value) == 2:
        lat, lon = value
    else:
        raise ConfigError(f"{where} must be {{lat = …, lon = …}} or [lat, lon], got {value!r}")
    if not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in (lat, lon)):
        raise ConfigError(f"{where} must hold numbers (degrees, not strings), got {value!r}")
    lat, lon = float(lat), float(lon)
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 360.0):
        raise ConfigError(f"{where} = ({lat}, {lon}) is not a valid latitude/longitude in degrees")
    return lat, lon


def parse_latlon(text: str, where: str) -> tuple[float, float]:
    """'LAT,LON' from the command line → (lat, lon) deg."""
    parts = text.split(",")
    if len(parts) != 2:
        raise ConfigError(f"{where} must be LAT,LON in degrees (e.g. 46.17,-121.52), got {text!r}")
    try:
        return _latlon([float(p) for p in parts], where)
    except ValueError:
        raise ConfigError(f"{where} must be LAT,LON in degrees (e.g. 46.17,-121.52), got {text!r}") from None


WAYPOINT_KEYS = ("lat", "lon", "speed_kts", "agl_m")


def _waypoints(value) -> tuple[WaypointSpec, ...]:
    """[[route.waypoint]] tables → WaypointSpecs (types checked here, ranges in :func:`check_settings`)."""
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ConfigError(f"[route] waypoint must be a list of tables ([[route.waypoint]] with lat, lon), "
                          f"got {value!r}")
    out = []
    for i, table in enumerate(value, start=1):
        where = f"[[route.waypoint]] {i}"
        unknown = set(table) - set(WAYPOINT_KEYS)
        if unknown:
            raise ConfigError(f"unknown key(s) {sorted(unknown)} in {where}; allowed: {list(WAYPOINT_KEYS)}")
        if not {"lat", "lon"} <= set(table):
            raise ConfigError(f"{where} needs lat and lon (degrees), got keys {sorted(table)}")
        lat, lon = _latlon([table["lat"], table["lon"]], where)
        extra = {}
        for key in ("speed_kts", "agl_m"):
            if key in table:
                v = table[key]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ConfigError(f"{where} ({lat:g}, {lon:g}): {key} must be a finite number, got {v!r}")
                extra[key] = float(v)
        out.append(WaypointSpec(lat, lon, **extra))
    return tuple(out)


def _coerce(section: str, cls, key: str, value):
    """Type-check one value against the dataclass field's default type."""
    where = f"[{section}] {key}"
    if key in ("start", "goal") or (section == "guidance" and key == "target"):
        return _latlon(value, where)
    if section == "route" and key == "waypoint":
        return _waypoints(value)
    if section == "route" and key == "file":
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(f"{where} must be the path of a route file (.plan, .geojson, .kml), got {value!r}")
        return value
    if section == "obstacles" and key == "files":
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, list) or not all(isinstance(v, str) for v in items):
            raise ConfigError(f"{where} must be a file path or a list of paths, got {value!r}")
        return tuple(items)
    if section == "obstacles" and key in ("cylinder", "wire"):
        items = [value] if isinstance(value, dict) else value
        if not isinstance(items, list) or not all(isinstance(v, dict) for v in items):
            raise ConfigError(f"{where} must be a list of tables ([[obstacles.{key}]]), got {value!r}")
        return tuple(items)
    if section == "terrain" and key == "truth_dem":
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(f"{where} must be the path of a DEM file (DTED, GeoTIFF), got {value!r}")
        return value
    if section == "world" and key in ("mean_wind_mps", "wind_from_deg", "truth_spread"):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{where} must be a finite number, got {value!r}")
        return float(value)
    if section == "world" and key == "gnss_outages":
        ok = isinstance(value, list) and all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                       and math.isfinite(v) for v in p) and 0 <= p[0] < p[1]
            for p in value)
        if not ok:
            raise ConfigError(f"{where} must be a list of [start_s, end_s] pairs with 0 <= start < end, "
                              f"e.g. [[60, 70]], got {value!r}")
        return tuple((float(a), float(b)) for a, b in value)
    if key == "spline_offsets_m":
        if not isinstance(value, list) or not value or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in value):
            raise ConfigError(f"{where} must be a non-empty list of positive numbers, got {value!r}")
        return tuple(float(v) for v in value)
    default = getattr(cls(), key)
    if key == "dem":
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, list) or not items or not all(isinstance(v, str) for v in items):
            raise ConfigError(f"{where} must be a file path or a non-empty list of paths, got {value!r}")
        return tuple(items)
    if key in ("q_weights", "r_weights"):
        if not isinstance(value, list) or len(value) != 4 or not all(isinstance(v, (int, float)) for v in value):
            raise ConfigError(f"{where} must be a list of 4 numbers, got {value!r}")
        return tuple(float(v) for v in value)
    if isinstance(default, bool) or isinstance(value, bool):
        if isinstance(default, bool) and isinstance(value, bool):
            return value
        raise ConfigError(f"{where} must be {'true or false' if isinstance(default, bool) else 'a number'}, "
                          f"got {value!r}")
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {value!r}")
        return value
    if isinstance(default, int):
        if not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{where} must be a finite number, got {value!r}")
        return float(value)
    raise ConfigError(f"{where}: unsupported value {value!r}")  # pragma: no cover - schema bug


def scenario_from_dict(doc: dict, source: str | None = None, name: str = "flight") -> Scenario:
    """Strictly validated Scenario from parsed TOML: unknown sections or keys are errors."""
    unknown = set(doc) - set(SECTIONS)
    if unknown:
        raise ConfigError(f"unknown section(s) {sorted(unknown)}; allowed: {sorted(SECTIONS)}")
    parts = {}
    for section, cls in SECTIONS.items():
        table = doc.get(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"[{section}] must be a table, got {table!r}")
        allowed = {f.name for f in fields(cls)}
        table = dict(table)
        for (sec, alias), key in KEY_ALIASES.items():
            if sec == section and alias in table:
                if key in table:
                    raise ConfigError(f"[{section}] has both {key} and its alias {alias}: keep one")
                table[key] = table.pop(alias)
        bad = set(table) - allowed
        if bad:
            raise ConfigError(f"unknown key(s) {sorted(bad)} in [{section}]; allowed: {sorted(allowed)}")
        parts[section] = cls(**{k: _coerce(section, cls, k, v) for k, v in table.items()})
    return Scenario(**parts, name=name, source=source)


def read_toml(path: str | Path, what: str) -> dict:
    """The parsed TOML file ``path``; ConfigError naming ``what`` (e.g. "scenario file") when it is
    missing, not TOML or not text."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{what} {str(p)!r} does not exist")
    try:
        return tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {str(p)!r} is not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {str(p)!r} is not a text file") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file."""
    p = Path(path)
    return scenario_from_dict(read_toml(p, "scenario file"), source=str(p.resolve()), name=p.stem)


def with_overrides(scenario: Scenario, **sections: dict) -> Scenario:
    """Scenario with some keys replaced (flags override the file); None values are ignored."""
    updated = {}
    for section, values in sections.items():
        current = getattr(scenario, section)
        values = {k: v for k, v in values.items() if v is not None}
        updated[section] = replace(current, **values) if values else current
    return replace(scenario, **updated)


def resolve_dem_paths(scenario: Scenario) -> list[str]:
    """DEM paths made absolute against the scenario file's folder (embedded names pass through)."""
    base = Path(scenario.source).parent if scenario.source else Path.cwd()
    out = []
    for item in scenario.terrain.dem:
        if item.startswith("embedded:"):
            out.append(item)
        else:
            path = Path(item).expanduser()
            out.append(str(path if path.is_absolute() else (base / path).resolve()))
    return out


def resolve_truth_dem(scenario: Scenario) -> str | None:
    """[terrain] truth_dem made absolute against the scenario file's folder (None without one)."""
    f = scenario.terrain.truth_dem
    if f is None or f.startswith("embedded:"):
        return f
    base = Path(scenario.source).parent if scenario.source else Path.cwd()
    path = Path(f).expanduser()
    return str(path if path.is_absolute() else (base / path).resolve())


def resolve_route_file(scenario: Scenario) -> Path | None:
    """[route] file made absolute against the scenario file's folder (None without one)."""
    f = scenario.route.file
    if f is None:
        return None
    base = Path(scenario.source).parent if scenario.source else Path.cwd()
    path = Path(f).expanduser()
    return path if path.is_absolute() else (base / path).resolve()


def speed_mps(route: RouteSection) -> float:
    """Nominal speed in m/s after range checks (positive, not absurd)."""
    v = route.speed_kts
    if not (math.isfinite(v) and 0.0 < v <= MAX_SPEED_KTS):
        raise ConfigError(f"nominal speed must be in (0, {MAX_SPEED_KTS:g}] kts, got {v:g} kts")
    return kts_to_mps(v)

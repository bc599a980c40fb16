"""The acceptance study of issue 12 ("a realistic world"): ``noe study world``.

Every flight is ``scenarios/mt_adams.toml`` (embedded DTED0, 3.6 km down the south flank) set up and flown
as ``noe fly`` flies it (:func:`noe.mission.prepare_flight`, :func:`noe.mission.fly`: the default MPC under
the supervisor, speed adaptation), with ``with_overrides(scenario, route={"speed_kts": v}, world={...})``:
the world's truth plant (atmosphere, drawn vehicle, rotor aerodynamics, lagged and delayed actuators) and
navigation (sensors + error-state filter; docs/world.md, docs/navigation.md).  Parts:

1. ``accept`` — the issue's targets: ``moderate`` turbulence, 5 m/s mean wind, truth vehicle ±10 %, seeds
   1–20 at 10 and 20 kts: 0 collisions, all reach, mean |AGL error| ≤ 0.25 m, max ≤ 1.2 m; the scenario as it
   is (a level entry onto the descending slope) and ``accept_on_path``, the same flights entered on the path
   (``[sim] entry = "on_path"``: trimmed along the route's initial slope, a segment flown mid-mission).
2. ``severe`` — ``severe`` with its own 45 kt mean wind and with a 5 m/s one: 0 collisions; what happens.
3. ``sweep`` — calm, light, moderate, severe (each with its own mean wind) × 10, 20, 30 kts × a few seeds:
   AGL error, clearance and control activity beside calm.
4. ``nav`` — the filter's consistency on the long flights of part 1 (NEES at instants 5 s apart against the
   95 % band of χ²(9N)/N) and flights with a 10 s GNSS outage (60–70 s).

Flights go through :mod:`noe.studies.sweep` (resumable; cached per code fingerprint); ``run(..., quick=True)``
flies a handful of 400 m flights.  The seed counts are sized for ≈ 45 min of one core (see ``PLAN``).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from noe.studies import common
from noe.studies.sweep import run_sweep

TITLE = "A realistic world (issue 12): Mt. Adams in wind and turbulence, a drawn vehicle, estimated navigation"

SCENARIO = common.REPO / "scenarios" / "mt_adams.toml"
FLIGHT_VERSION = 2
"""Bumped when :func:`fly_world` changes what it measures (part of every job, so cached flights are re-flown)."""

TARGET_AGL_MEAN_M = 0.25
TARGET_AGL_MAX_M = 1.2
"""Issue 12's targets for part 1 (the thesis' Table 4-2 figures for its perfect world): every flight's mean
|AGL error| ≤ 0.25 m and max |AGL error| ≤ 1.2 m, 0 collisions, every flight reaches the goal."""

ACCEPT_WORLD = {"preset": "moderate", "mean_wind_mps": 5.0, "truth_spread": 0.1}
SEVERE_WORLDS = {"severe (45 kt)": {"preset": "severe"},
                 "severe, 5 m/s wind": {"preset": "severe", "mean_wind_mps": 5.0}}
SWEEP_PRESETS = ("calm", "light", "moderate", "severe")
OUTAGE_S = (60.0, 70.0)
NEES_DOF = 9
NEES_FROM_S = 5.0
NEES_EVERY_S = 5.0
"""NEES samples: the navigation log's ``nees`` (9 dof: position, velocity, attitude) at t = 5, 10, 15, … s —
5 s apart; t = 0 (the drawn initial error itself) is left out.  They are not independent: the attitude errors
(the tilt/accelerometer-bias pair, observable only through the vehicle's accelerations) stay correlated for
minutes, so :func:`nees_consistency` measures their correlation time before it draws a band."""

PLAN = {
    # part: (speeds kts, seeds); sized from the measured wall time per flight (world.md, "Cost")
    "full": {"accept": ((10, 20), tuple(range(1, 21))), "severe": ((10, 20), tuple(range(1, 9))),
             "sweep": ((10, 20, 30), tuple(range(1, 4))), "outage": ((10,), (1, 2, 3))},
    "quick": {"accept": ((20,), (1, 2)), "severe": ((20,), (1,)), "sweep": ((20,), (1,)), "outage": ((10,), (1,))},
}
QUICK_LENGTH_M = 400.0
QUICK_OUTAGE_S = (20.0, 30.0)
SERIES_EVERY = 10  # control steps between stored AGL-error samples (0.5 s)
START_S = 5.0
"""A diagnostic beside (never instead of) the targets: the max |AGL error| from t = 5 s on, after the start
transient (the level entry onto the descending slope, flown with the truth's rate-limited thrust)."""


def flight_entry_bound_m(prepared, dt: float = 0.05, climb: bool = False) -> tuple[float, float]:
    """:func:`entry_bound_m` for a prepared flight's (``noe.mission.prepare_flight``) level entry at its nominal
    speed, with the presets' thrust actuator (noe.world.truth.preset_actuators) from the model vehicle's level
    trim thrust there: cutting the thrust (``climb`` False) or commanding the model's most (``climb``: the
    bound under a rising terrain; a truth vehicle drawn heavier has less, so the bound is a floor)."""
    from noe.guidance.speed import EntryActuator

    route = prepared.route
    act = EntryActuator.preset(route.speed_mps, route.heading_rad, route.agl_m, dt)
    return act.bound(prepared.terrain, route.start_ne, route.heading_rad, route.speed_mps, climb)


def scenario_entry_bound_m(speed_kts: float, dt: float = 0.05) -> tuple[float, float]:
    """:func:`flight_entry_bound_m` for :data:`SCENARIO`'s level entry at ``speed_kts``."""
    from noe.mission import prepare_flight
    from noe.scenario import load_scenario, with_overrides

    return flight_entry_bound_m(prepare_flight(with_overrides(load_scenario(SCENARIO),
                                                              route={"speed_kts": float(speed_kts)})), dt)


# ------------------------------------------------------------------------------------------- one flight


def _world_key(world: dict) -> str:
    parts = [world["preset"]]
    if "mean_wind_mps" in world:
        parts.append(f"w{world['mean_wind_mps']:g}")
    if "truth_spread" in world:
        parts.append(f"s{world['truth_spread']:g}")
    if world.get("gnss_outages"):
        parts.append("out" + "+".join(f"{a:g}-{b:g}" for a, b in world["gnss_outages"]))
    return "_".join(parts)


def job(world: dict, speed_kts: float, seed: int, quick: bool, entry: str = "level") -> dict:
    """A sweep job: the world (``[world]`` keys), speed, seed and entry (``[sim] entry``); quick jobs fly 400 m
    instead of 3.6 km."""
    w = {**world, "seed": int(seed)}
    suffix = "" if entry == "level" else f"_{entry}"
    return {"key": f"{_world_key(w)}_{speed_kts:g}kts_seed{seed}{suffix}", "world": w, "speed_kts": float(speed_kts),
            "length_m": QUICK_LENGTH_M if quick else None, "version": FLIGHT_VERSION, "entry": entry}


COMPONENT_LAGS_S = (5.0, 60.0, 200.0)


def _normalised_error_stats(z: np.ndarray, dt: float) -> dict:
    """Of one error over its 1σ, z = err/σ (a consistent filter: unit variance, zero mean): ``msq`` the mean z²,
    ``corr`` its autocorrelation E[z_t z_(t+L)] / E[z²] at each lag of :data:`COMPONENT_LAGS_S` (NaN if the
    series is shorter)."""
    z = np.asarray(z, dtype=float)
    msq = float(np.mean(z * z)) if z.size else math.nan
    corr = []
    for lag_s in COMPONENT_LAGS_S:
        L = int(round(lag_s / dt))
        corr.append(float(np.mean(z[:-L] * z[L:]) / msq) if 0 < L < z.size - 1 and msq > 0 else math.nan)
    return {"msq": msq, "corr": corr}


def _rms(a) -> float:
    a = np.asarray(a, float)
    return float(np.sqrt(np.mean(a ** 2))) if a.size else math.nan


def fly_world(job: dict) -> dict:
    """One Mt. Adams flight in the job's world; the metrics the study reports (module docstring)."""
    from noe.mission import fly as fly_prepared
    from noe.mission import prepare_flight
    from noe.scenario import load_scenario, with_overrides
    from noe.terrain import LocalFrame
    from noe.vehicle import State
    from noe.world.atmosphere import Atmosphere
    from noe.world.navigation import ERROR_NAMES

    sc = load_scenario(SCENARIO)
    route = {"speed_kts": job["speed_kts"]}
    if job["length_m"]:
        lat, lon = LocalFrame(*sc.route.start).to_geodetic(-job["length_m"], 0.0)  # the route runs south
        route["goal"] = (float(lat), float(lon))
    world = dict(job["world"])
    if "gnss_outages" in world:
        world["gnss_outages"] = tuple(tuple(float(v) for v in p) for p in world["gnss_outages"])
    sc = with_overrides(sc, route=route, world=world, sim={"time_limit_s": job.get("time_limit_s"),
                                                                      "entry": job.get("entry", "level")})
    wall = time.perf_counter()
    prepared = prepare_flight(sc)
    r = fly_prepared(prepared) if job.get("ablation") is None else _fly_ablated(prepared, job["ablation"])
    wall = time.perf_counter() - wall
    s = r.summary
    dt = prepared.mpc.dt
    u = np.asarray(r.u, float)
    rate_rms = np.sqrt(np.mean((np.diff(u, axis=0) / dt) ** 2, axis=0)) if len(u) > 1 else np.full(4, math.nan)
    # the share of the cyclic's variance (after the first 20 s) at the MPC's update rate and its harmonics
    n_u = prepared.mpc.update_steps
    cyc = u[int(20.0 / dt):, 1:3]
    if len(cyc) >= 4 * n_u:
        spec = np.abs(np.fft.rfft(cyc - cyc.mean(axis=0), axis=0)) ** 2
        f = np.fft.rfftfreq(len(cyc), dt)
        f_u = 1.0 / (n_u * dt)
        near = np.abs(f / f_u - np.round(f / f_u)) * f_u < 0.05
        near &= f > 0.5 * f_u
        update_share = float(spec[near].sum() / spec[1:].sum())
    else:
        update_share = math.nan
    out = {
        "status": r.status.value, "reached": bool(r.status.ok), "message": r.message,
        "collision": r.status.value in ("ground_collision", "obstacle_collision"),
        "wall_s": wall, "sim_time_s": s["sim_time_s"], "mean_ground_speed_mps": s["mean_ground_speed_mps"],
        "agl_mean_m": s["agl_error_mean_abs_m"], "agl_max_m": s["agl_error_max_abs_m"],
        "min_clearance_m": s["min_clearance_m"], "xt_mean_m": s["cross_track_error_mean_abs_m"],
        "xt_max_m": s["cross_track_error_max_abs_m"],
        "backup": s["interventions"]["backup"], "backup_s": s["backup_s"],
        "min_speed_mps": (s.get("speed_adaptation") or {}).get("min_speed_mps"),
        "control_rate_rms": [float(v) for v in rate_rms], "control_std": [float(v) for v in np.std(u, axis=0)],
        "cyclic_update_share": update_share,
        "wind_from_deg": None, "estimation": None, "nees": None, "outage": None,
    }
    w = job["world"]
    if w["preset"] != "calm" and "wind_from_deg" not in w:
        out["wind_from_deg"] = Atmosphere.preset(w["preset"], w["seed"]).direction_from_deg
    agl_err = np.asarray(r.agl, float) - prepared.route.agl_m
    t_all = np.asarray(r.t, float)
    k_max = int(np.argmax(np.abs(agl_err)))
    late = t_all >= START_S
    out["agl_max_t_s"] = float(t_all[k_max])
    out["agl_max_after_start_m"] = float(np.max(np.abs(agl_err[late]))) if np.any(late) else math.nan
    dist = np.hypot(r.x[:, State.N] - r.x[0, State.N], r.x[:, State.E] - r.x[0, State.E])
    out["series"] = {"dist_m": [float(v) for v in dist[::SERIES_EVERY]],
                     "agl_err_m": [float(v) for v in agl_err[::SERIES_EVERY]]}
    if r.x_est is not None and s.get("estimation", {}).get("mode") == "estimated":
        est = dict(s["estimation"])
        out["estimation"] = est
        # the AGL error the controller saw (its estimate − 6 m) and the estimate's own AGL error (estimate − truth):
        # true AGL error = seen − estimate error
        xe = np.asarray(r.x_est, float)
        agl_est = -xe[:, State.D] - np.asarray(prepared.terrain.elevation(xe[:, State.N], xe[:, State.E]), float)
        seen = agl_est - prepared.route.agl_m
        out["agl_split"] = {"true_rms_m": _rms(agl_err), "seen_rms_m": _rms(seen),
                            "estimate_rms_m": _rms(agl_est - np.asarray(r.agl, float)),
                            "estimate_at_start_m": float(agl_est[0] - r.agl[0])}
        log = r.navigation
        t = np.asarray(log["t"], float)
        nees = np.asarray(log["nees"], float)
        ts = np.arange(NEES_FROM_S, t[-1] + 1e-9, NEES_EVERY_S)
        idx = np.searchsorted(t, ts - 1e-9)
        lag = int(round(NEES_EVERY_S / dt))
        x0, x1 = nees[:-lag], nees[lag:]
        late_rows = t >= NEES_FROM_S
        out["nees"] = {"samples": [float(v) for v in nees[idx]], "all_rows_mean": float(np.mean(nees)),
                       "lag_corr": float(np.corrcoef(x0, x1)[0, 1]) if len(x0) > 2 else math.nan,
                       # each error's own consistency: mean (error / filter 1σ)² over the rows from NEES_FROM_S,
                       # and how long it holds: the correlation of error/1σ at COMPONENT_LAGS_S
                       "components": {c: _normalised_error_stats(np.asarray(log[f"err_{c}"])[late_rows]
                                                                 / np.asarray(log[f"sd_{c}"])[late_rows], dt)
                                      for c in ERROR_NAMES}}
        if w.get("gnss_outages"):
            t0, t1 = w["gnss_outages"][0]
            eh = np.hypot(log["err_n"], log["err_e"])
            sd = np.hypot(log["sd_n"], log["sd_e"])
            inside = (t >= t0) & (t <= t1 + 0.1)  # the last fix before the outage is fused 0.1 s (the horizon) late
            before = (t >= t0 - 5.0) & (t < t0)
            after = (t >= t1 + 5.0) & (t <= t1 + 10.0)
            agl_e = np.abs(np.asarray(log["agl_est"]) - np.asarray(log["agl_true"]))
            win = (t >= t0 - 10.0) & (t <= t1 + 20.0)
            out["outage"] = {
                "t0": t0, "t1": t1, "flown_past": bool(t[-1] > t1 + 10.0),
                "eh_before_rms_m": _rms(eh[before]), "eh_max_m": float(np.max(eh[inside])),
                "eh_end_m": float(eh[inside][-1]), "sd_max_m": float(np.max(sd[inside])),
                "eh_over_sd_max": float(np.max(eh[inside] / sd[inside])),
                "agl_err_max_m": float(np.max(agl_e[inside])),
                "eh_after_max_m": float(np.max(eh[after])) if np.any(after) else math.nan,
                "series": {"t": [float(v) for v in t[win][::2]], "eh": [float(v) for v in eh[win][::2]],
                           "sd": [float(v) for v in sd[win][::2]]},
            }
    return out


ABLATIONS = {
    "world": (),
    "no turbulence": ("turbulence",),
    "no rotor aerodynamics": ("rotor",),
    "no lags, rate limits, delay": ("actuators",),
    "no turbulence, rotor, actuators": ("turbulence", "rotor", "actuators"),
    "model vehicle (turbulence kept)": ("vehicle",),
}
"""Part 5: the world of part 1 with pieces taken out of the truth plant (perfect navigation throughout, so the
estimator's part is the difference to part 1's flights): ``turbulence`` (the 5 m/s sheared mean wind stays),
``rotor`` (:class:`noe.world.RotorAero`), ``actuators`` (lags, rate limits, delay), ``vehicle`` (the model's own
parameters, rotor and actuators: only the atmosphere differs)."""
ABLATION_SEEDS = (1, 2, 3)
ABLATION_SPEED_KTS = 20.0
ABLATION_TIME_S = 120.0


def _fly_ablated(prepared, remove):
    """``prepared`` flown as :func:`noe.mission.fly` flies it, but with perfect navigation and the truth plant of
    its ``[world]`` without the pieces in ``remove`` (see :data:`ABLATIONS`)."""
    from noe.sim import run_closed_loop
    from noe.world import TruthPlant, world_preset
    from noe.world.atmosphere import Atmosphere
    from noe.world.navigation import Navigation

    w, dt = prepared.scenario.world, prepared.mpc.dt
    atm, kw = world_preset(w.preset, w.seed, prepared.params, dt=dt, terrain=prepared.terrain,
                           mean_wind_mps=w.mean_wind_mps, wind_from_deg=w.wind_from_deg, spread=w.truth_spread)
    if "turbulence" in remove:
        atm = Atmosphere(atm.wind_20ft_mps, atm.direction_from_deg, turbulence_w20_mps=0.0, terrain=prepared.terrain,
                         span_m=atm.span_m, seed=w.seed)
    if "rotor" in remove:
        kw.pop("rotor")
    if "actuators" in remove:
        for k in ("actuator_tau_s", "rate_limit", "delay_s"):
            kw.pop(k)
    if "vehicle" in remove:
        kw = {"params": prepared.params}
    return run_closed_loop(
        prepared.terrain, prepared.route, prepared.mpc, prepared.params, frame=prepared.frame,
        time_limit_s=prepared.time_limit_s, settings=prepared.settings, reference=prepared.reference,
        obstacles=prepared.obstacles, supervise=prepared.scenario.sim.supervisor, speed=prepared.speed,
        plant=TruthPlant(dt=dt, atmosphere=atm, **kw),
        navigation=Navigation(prepared.terrain, dt, perfect=True, params=prepared.params),
        entry=prepared.scenario.sim.entry, plant_start=w.truth_start)


# ------------------------------------------------------------------------------------------- the study


def _plan(quick: bool) -> dict[str, list[dict]]:
    p = PLAN["quick" if quick else "full"]
    parts: dict[str, list[dict]] = {}
    speeds, seeds = p["accept"]
    parts["accept"] = [job(ACCEPT_WORLD, v, s, quick) for v in speeds for s in seeds]
    parts["accept_on_path"] = [job(ACCEPT_WORLD, v, s, quick, entry="on_path") for v in speeds for s in seeds]
    speeds, seeds = p["severe"]
    parts["severe"] = [job(wld, v, s, quick) for wld in SEVERE_WORLDS.values() for v in speeds for s in seeds]
    speeds, seeds = p["sweep"]
    parts["sweep"] = [job({"preset": name}, v, s, quick) for name in SWEEP_PRESETS for v in speeds
                      for s in (seeds[:1] if name == "calm" else seeds)]  # calm has no random part
    speeds, seeds = p["outage"]
    outage = QUICK_OUTAGE_S if quick else OUTAGE_S
    parts["outage"] = [job({**ACCEPT_WORLD, "gnss_outages": [list(outage)]}, v, s, quick) for v in speeds
                       for s in seeds]
    parts["ablation"] = []
    for remove in ABLATIONS.values():
        for s in ABLATION_SEEDS[:1] if quick else ABLATION_SEEDS:
            j = job(ACCEPT_WORLD, ABLATION_SPEED_KTS, s, quick)
            j["key"] = f"ablation_{'-'.join(remove) or 'none'}_{j['key']}"
            j["ablation"], j["time_limit_s"] = list(remove), (None if quick else ABLATION_TIME_S)
            parts["ablation"].append(j)
    return parts


def nees_band(n: float, prob: float = 0.95, dof: int = NEES_DOF) -> tuple[float, float]:
    """The two-sided ``prob`` interval of the mean of n independent χ²(dof) draws: χ²(dof·n)/n quantiles
    (n may be an effective, non-integer count)."""
    import scipy.stats

    a = 0.5 * (1.0 - prob)
    return (float(scipy.stats.chi2.ppf(a, dof * n) / n), float(scipy.stats.chi2.ppf(1.0 - a, dof * n) / n))


def nees_consistency(flights: list[list[float]], prob: float = 0.95, dof: int = NEES_DOF) -> dict:
    """Consistency of the NEES samples of independent flights (seeds), each a series 5 s apart.

    The samples of one flight are correlated (the attitude errors for minutes), so a band that takes them as
    independent is too narrow; N correlated samples carry the information of N/τ independent ones, τ the
    integrated autocorrelation time (in samples; 1 for independent ones).  Two estimates of τ, on the flights'
    common length k:

    * ``tau_window``: :func:`emcee.autocorr.integrated_time` over the flights as independent chains (their
      ACFs averaged, each centred on its own mean; Sokal's window c = 5).  Its window stops at ≈ 5τ and
      misses a small slow tail — within a few per cent for one AR(1) mode, biased low when a slow mode
      carries a small share of the variance (tests/studies/test_world_study.py);
    * ``tau_batch`` (batch means, each flight a batch): τ = k · Var(flight means) / Var(samples), the
      definition of τ itself (Var of a mean of k correlated samples = τ σ² / k) for k ≫ τ, every lag inside
      a flight counted; relative standard error ≈ √(2/(R − 1)) for R flights.

    ``tau`` = ``tau_batch`` (≥ 1), ``n_eff`` = samples / τ, ``band`` the χ²(dof·n_eff)/n_eff interval of the
    pooled mean and ``flight_bands`` each flight's with N/τ; ``window_band`` the same with ``tau_window``.
    Two more views, each with what it assumes:

    * ``seed_t``: only the flights' independence assumed — the t interval of the mean of the flights'
      means (``ci``) and the two-sided p-value of "mean NEES = dof".
    * ``per_time``: Bar-Shalom, Li & Kirubarajan (2001, §5.4): the across-flight mean at each sample time
      against χ²(dof·R)/R for R flights; a consistent filter is inside at ≈ ``prob`` of the times.
    """
    import emcee
    import scipy.stats

    series = [np.asarray(f, dtype=float) for f in flights]
    pooled = np.concatenate(series)
    k = min(len(f) for f in series)
    chains = np.stack([f[:k] for f in series], axis=1)  # (samples, flights)
    tau_window = max(float(emcee.autocorr.integrated_time(chains[:, :, None], c=5, tol=0, quiet=True)[0]), 1.0)
    r = len(series)
    tau_batch = (float(k * chains.mean(axis=0).var(ddof=1) / chains.var()) if r > 1 else math.nan)
    tau = max(tau_batch, 1.0) if math.isfinite(tau_batch) else tau_window
    n_eff = len(pooled) / tau

    def band(n: float) -> tuple[float, float]:
        return nees_band(n, prob, dof)

    means = np.array([f.mean() for f in series])
    half = t_half_width(means, prob)
    p_value = float(scipy.stats.ttest_1samp(means, dof).pvalue) if r > 1 else math.nan
    lo_t, hi_t = band(r)
    across = chains.mean(axis=1)
    inside = (across >= lo_t) & (across <= hi_t)
    return {"mean": float(pooled.mean()), "samples": len(pooled), "tau": tau, "tau_window": tau_window,
            "tau_batch": tau_batch, "n_eff": n_eff, "band": band(n_eff),
            "window_band": band(len(pooled) / tau_window),
            "flight_bands": [band(len(f) / tau) for f in series],
            "seed_t": {"ci": (float(means.mean()) - half, float(means.mean()) + half), "p": p_value},
            "per_time": {"band": (lo_t, hi_t), "times": k, "inside": float(np.mean(inside)),
                         "above": float(np.mean(across > hi_t)), "below": float(np.mean(across < lo_t))}}


def t_half_width(values, prob: float = 0.95) -> float:
    """Half-width of the two-sided ``prob`` t interval of the mean of ``values`` (independent draws)."""
    import scipy.stats

    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return math.inf
    return float(scipy.stats.t.ppf(0.5 + 0.5 * prob, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))


def _statuses(rs) -> str:
    counts: dict[str, int] = {}
    for r in rs:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))


def _met(ok: bool) -> str:
    return "met" if ok else "**missed**"


def _seeds(jobs) -> str:
    seeds = sorted({j["world"]["seed"] for j in jobs})
    if seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"{seeds[0]}–{seeds[-1]}"
    return ", ".join(map(str, seeds))


def run(out_dir: Path, workers: int, quick: bool = False) -> Path:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    parts = _plan(quick)
    seen, jobs = set(), []
    for name in ("accept", "accept_on_path", "outage", "ablation", "severe", "sweep"):  # the targets first
        js = parts[name]
        for j in js:
            if j["key"] not in seen:
                seen.add(j["key"])
                jobs.append(j)
    wall = time.perf_counter()
    results = run_sweep(jobs, fly_world, common.cache_dir(out_dir, "world", quick), workers, label="world")
    by_key = {j["key"]: r for j, r in zip(jobs, results)}
    res = {name: [by_key[j["key"]] for j in js] for name, js in parts.items()}
    wall = time.perf_counter() - wall

    csv_rows = []
    for name, js in parts.items():
        for j, r in zip(js, res[name]):
            est = r["estimation"] or {}
            csv_rows.append([name, j["key"], j["world"]["preset"], j["world"].get("mean_wind_mps", ""),
                             r["wind_from_deg"] if r["wind_from_deg"] is not None else "",
                             j["world"].get("truth_spread", ""), j["speed_kts"], j["world"]["seed"], r["status"],
                             r["sim_time_s"], r["mean_ground_speed_mps"], r["agl_mean_m"], r["agl_max_m"],
                             r["min_clearance_m"], r["xt_mean_m"], r["xt_max_m"], r["backup"],
                             *r["control_rate_rms"], *r["control_std"],
                             est.get("position_m", ""), est.get("agl_m", ""),
                             (r["nees"] or {}).get("all_rows_mean", ""), r["wall_s"]])
    common.write_csv(out_dir / "world.csv",
                     ["part", "key", "preset", "mean_wind_mps", "wind_from_deg", "truth_spread", "speed_kts", "seed",
                      "status", "sim_time_s", "mean_ground_speed_mps", "agl_err_mean_abs_m", "agl_err_max_abs_m",
                      "min_clearance_m", "xt_mean_abs_m", "xt_max_abs_m", "backups", "rate_rms_T_MR_mps3",
                      "rate_rms_theta_R_radps", "rate_rms_theta_P_radps", "rate_rms_T_TR_mps3", "std_T_MR_mps2",
                      "std_theta_R_rad", "std_theta_P_rad", "std_T_TR_mps2", "est_rms_position_m", "est_rms_agl_m",
                      "nees_mean_all_rows", "wall_s"], csv_rows)

    md = [f"## {TITLE}", ""]
    md += [("*Quick mode: 400 m flights, a handful of seeds — a smoke test, not the study.*" if quick else
            "Every flight is `scenarios/mt_adams.toml` (embedded DTED0, 3.6 km north→south down Mt. Adams' south "
            "flank, 6 m AGL) as `noe fly` flies it (default MPC, supervisor, speed adaptation), in the world of "
            "`[world]` (docs/world.md, docs/navigation.md): the truth plant (MIL-F-8785C mean wind with shear from "
            "a direction drawn from the seed, Dryden turbulence of the preset's intensity, the drawn truth vehicle, "
            "rotor aerodynamics, lagged/rate-limited actuators, one period of delay) and estimated navigation "
            "(GNSS, IMU, magnetometer, baro, radar altimeter into the error-state filter); the controller reads "
            "the estimate, every metric is of the truth."), ""]

    md += _summary(parts, res)
    md += _part_accept(parts["accept"], res["accept"], out_dir, parts["sweep"], res["sweep"])
    md += _part_accept(parts["accept_on_path"], res["accept_on_path"], out_dir, parts["sweep"], res["sweep"],
                       entry="on_path")
    md += _part_severe(parts["severe"], res["severe"])
    md += _part_sweep(parts["sweep"], res["sweep"], out_dir)
    md += _part_nav(parts, res, out_dir, quick)
    md += _part_ablation(parts["ablation"], res["ablation"], res["accept"], parts["accept"])
    walls = [r["wall_s"] for r in results]

    def per_sim_s(js, rs, **match):
        sel = [r for j, r in zip(js, rs) if all(j.get(k) == v for k, v in match.items())]
        return sum(r["wall_s"] for r in sel) / max(sum(r["sim_time_s"] for r in sel), 1e-9)

    est_cost = per_sim_s(parts["accept"], res["accept"], speed_kts=ABLATION_SPEED_KTS)
    perfect_cost = per_sim_s(parts["ablation"], res["ablation"], ablation=[])
    md += ["### Cost", "",
           f"{len(jobs)} flights, {sum(walls) / 60:.1f} min of flight computing (this run: {wall / 60:.1f} min "
           f"with cached flights reused, {workers} worker{'s' if workers != 1 else ''}); per flight "
           f"{min(walls):.0f}–{max(walls):.0f} s.  " + ("" if quick else
           f"Asked for: 20 seeds in part 2 and ≈ 5 in part 3, the whole study within ≈ 45 min of one core; from a "
           f"first timing (≈ 40 s for a 10 kts flight with estimated navigation) "
           f"they are {len(PLAN['full']['severe'][1])} (part 2) and {len(PLAN['full']['sweep'][1])} (part 3), "
           f"part 1 has all {len(PLAN['full']['accept'][1])}; the flights took "
           f"{sum(walls) / 60:.0f} min in all, " + ("within" if sum(walls) <= 45 * 60 else "over") + " that budget.  "
           f"Most of a flight's time is the navigation: at {ABLATION_SPEED_KTS:g} kts a flight costs "
           f"{est_cost * 1e3:.0f} ms of computing per simulated second with estimated navigation, "
           f"{perfect_cost * 1e3:.0f} ms with perfect navigation (part 5)."),
           ""]
    path = out_dir / "world.md"
    path.write_text("\n".join(md) + "\n")
    return path


def _speed_rows(jobs, rs):
    speeds = sorted({j["speed_kts"] for j in jobs})
    return [(v, [r for j, r in zip(jobs, rs) if j["speed_kts"] == v]) for v in speeds]


def _part_accept(jobs, rs, out_dir, sweep_jobs, sweep_rs, entry: str = "level") -> list[str]:
    on_path = entry == "on_path"
    md = [("### 1b. The same flights entered on the path" if on_path else
           "### 1. The targets: moderate turbulence, 5 m/s mean wind, truth vehicle ±10 %"), ""]
    if on_path:
        md += ["Part 1's flights (same worlds, seeds and speeds) with `[sim] entry = \"on_path\"`: the vehicle starts "
               "trimmed along the route's first second (descending at the slope under the start) instead of in level "
               "flight — a segment flown mid-mission, what a user measures tracking on.  The scenario file itself "
               "keeps the level entry (part 1 is the issue's flight as specified).", ""]
    md += [
          f"`preset = \"moderate\"`, `mean_wind_mps = 5.0` (the turbulence keeps the preset's W20 = 30 kt "
          f"intensity: σ_u = σ_v = 2.98 m/s, σ_w = 1.54 m/s at 6 m), `truth_spread = 0.1`, seeds {_seeds(jobs)} at "
          "each speed; the truth vehicle starts in its own steady flight with its actuators there and the "
          "controller's offset estimate settled on it (`[world] truth_start = \"own_trim\"`, docs/world.md).  Per "
          "flight: its mean and max |AGL error| (true AGL − 6 m over the whole flight); the table gives their mean and "
          "worst over the seeds.", ""]
    rows, targets = [], []
    for v, group in _speed_rows(jobs, rs):
        means = np.array([r["agl_mean_m"] for r in group])
        maxes = np.array([r["agl_max_m"] for r in group])
        est = [r["estimation"] or {} for r in group]
        rows.append([f"{v:g} kts", len(group), sum(r["reached"] for r in group), sum(r["collision"] for r in group),
                     float(np.mean(means)), float(np.max(means)), float(np.mean(maxes)), float(np.max(maxes)),
                     float(min(r["min_clearance_m"] for r in group)), float(np.mean([r["xt_max_m"] for r in group])),
                     float(max(r["xt_max_m"] for r in group)),
                     float(np.mean([e.get("position_m", math.nan) for e in est])),
                     float(np.mean([e.get("agl_m", math.nan) for e in est]))])
        n, reached, coll = len(group), sum(r["reached"] for r in group), sum(r["collision"] for r in group)
        targets += [[f"{v:g} kts", "collisions", "0", f"{coll} of {n}", _met(coll == 0)],
                    [f"{v:g} kts", "reach the goal", f"all {n}", f"{reached} of {n}"
                     + ("" if reached == n else f" ({_statuses(group)})"), _met(reached == n)],
                    [f"{v:g} kts", "mean |AGL error| per flight", f"≤ {TARGET_AGL_MEAN_M:g} m",
                     f"worst {np.max(means):.3f} m (mean {np.mean(means):.3f})",
                     _met(bool(np.max(means) <= TARGET_AGL_MEAN_M))],
                    [f"{v:g} kts", "max |AGL error| per flight", f"≤ {TARGET_AGL_MAX_M:g} m",
                     f"worst {np.max(maxes):.3f} m (mean {np.mean(maxes):.3f}; "
                     f"{int(np.sum(maxes > TARGET_AGL_MAX_M))} of {n} above)",
                     _met(bool(np.max(maxes) <= TARGET_AGL_MAX_M))]]
    md += [common.md_table(["speed", "quantity", "target", "measured", ""], targets), "",
           common.md_table(["speed", "flights", "reached", "collisions", "mean|AGL| m: mean", "worst",
                            "max|AGL| m: mean", "worst", "min clearance m", "max cross-track m: mean", "worst",
                            "est. RMS position m", "est. RMS AGL m"], rows, fmt="{:.3g}", align="lrrrrrrrrrrrr"), ""]
    split_rows = []
    for v, group in _speed_rows(jobs, rs):
        sp = [r["agl_split"] for r in group if r.get("agl_split")]
        if sp:
            split_rows.append([f"{v:g} kts", float(np.mean([d["true_rms_m"] for d in sp])),
                               float(np.mean([d["seen_rms_m"] for d in sp])),
                               float(np.mean([d["estimate_rms_m"] for d in sp]))])
    diag = []
    for v, group in _speed_rows(jobs, rs):
        maxes = np.array([r["agl_max_m"] for r in group])
        late = np.array([r["agl_max_after_start_m"] for r in group])
        at = np.array([r["agl_max_t_s"] for r in group])
        start_est = [abs(r["agl_split"]["estimate_at_start_m"]) for r in group if r.get("agl_split")]
        calm = [r for j, r in zip(sweep_jobs, sweep_rs) if j["world"]["preset"] == "calm" and j["speed_kts"] == v
                and not on_path]  # the sweep flies the level entry
        calm_max = f"{calm[0]['agl_max_m']:.3g} at t = {calm[0]['agl_max_t_s']:.1f} s" if calm else "–"
        bound = "–" if on_path else "{:.3g} at t = {:.2f} s".format(*scenario_entry_bound_m(v))
        diag.append([f"{v:g} kts", calm_max, bound, int(np.sum(maxes > TARGET_AGL_MAX_M)),
                     int(np.sum((maxes > TARGET_AGL_MAX_M) & (at < START_S))),
                     float(np.max(late)), int(np.sum(late > TARGET_AGL_MAX_M)),
                     float(np.max(start_est)) if start_est else math.nan])
    md += [(f"Diagnostic (not a target): where the largest |AGL error| happens, and the estimate's AGL error at "
            f"t = 0 (last column).  The max over t ≥ {START_S:g} s shows the flight after its start:") if on_path else
           (f"Diagnostic (not a target): where the largest |AGL error| happens.  The start is the hardest moment: "
            f"the flight starts in trimmed *level* flight at 6 m over a slope that descends at 10–27°, so the first "
            f"update cuts the thrust toward zero to follow it down — the calm world, whose plant is the model with "
            f"ideal actuators, has its own max there (first column); the truth vehicle's thrust is rate-limited "
            f"(2 g/s), lagged (0.07 s) and delayed (one period) and starts at its trim thrust, so the cut takes "
            f"≈ 0.45 s and the vehicle is carried level over the falling slope meanwhile.  No controller can do better "
            f"than cutting the thrust to zero at t = 0 (second column: noe.world.truth.entry_bound_m, that cut "
            f"through the truth's thrust actuator, attitude level; the target is out of reach where it exceeds "
            f"{TARGET_AGL_MAX_M:g} m).  The navigation filter's "
            f"first estimate (last column: its AGL error at t = 0) is what the first MPC update acts on.  The max "
            f"over t ≥ {START_S:g} s shows the flight after that start:"), "",
           common.md_table(["speed", "calm: max |AGL error| m", "least max any controller m",
                            f"flights with max > {TARGET_AGL_MAX_M:g} m",
                            f"… of which max at t < {START_S:g} s", f"worst max for t ≥ {START_S:g} s m",
                            f"flights > {TARGET_AGL_MAX_M:g} m for t ≥ {START_S:g} s",
                            "worst |estimate − true AGL| at t = 0 m"], diag, fmt="{:.3g}", align="lrrrrrrr"), ""]
    if split_rows:
        md += ["Where the AGL error comes from (RMS over the flight, mean over the seeds): the true error is the "
               "error the controller saw in its estimate minus the estimate's own AGL error.", "",
               common.md_table(["speed", "true AGL error RMS m", "seen by the controller (estimate − 6 m) RMS m",
                                "estimate − truth RMS m"], split_rows, fmt="{:.3g}", align="lrrr"), ""]
    fig, ax = common.figure(9, 4.5, nrows=1, ncols=2)
    for v, group in _speed_rows(jobs, rs):
        seeds = [j["world"]["seed"] for j in jobs if j["speed_kts"] == v]
        ax[0, 0].plot(seeds, [r["agl_mean_m"] for r in group], "o-", label=f"{v:g} kts")
        ax[0, 1].plot(seeds, [r["agl_max_m"] for r in group], "o-", label=f"{v:g} kts")
    for a, target, lab in ((ax[0, 0], TARGET_AGL_MEAN_M, "mean |AGL error| (m)"),
                           (ax[0, 1], TARGET_AGL_MAX_M, "max |AGL error| (m)")):
        a.axhline(target, color="k", ls="--", lw=1, label=f"target {target:g} m")
        a.set_xlabel("seed")
        a.set_ylabel(lab)
        a.set_ylim(bottom=0)
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("Mt. Adams, moderate turbulence, 5 m/s mean wind, truth vehicle ±10 %"
                 + (", entered on the path" if on_path else ""))
    name = "world_accept_on_path.png" if on_path else "world_accept.png"
    md += [f"![accept]({common.save(fig, out_dir / name)})", ""]
    return md


def _part_severe(jobs, rs) -> list[str]:
    md = ["### 2. Severe turbulence", "",
          f"`preset = \"severe\"` (W20 = 45 kt = 23.2 m/s mean wind, σ_u = 4.47 m/s), and the same with "
          f"`mean_wind_mps = 5.0` (severe turbulence, light mean wind); truth vehicle ±10 % (the preset's); seeds "
          f"{_seeds(jobs)}.  Target: 0 collisions.", ""]
    rows = []
    for label, world in SEVERE_WORLDS.items():
        sub = [(j, r) for j, r in zip(jobs, rs) if {k: v for k, v in j["world"].items() if k != "seed"} == world]
        for v, group in _speed_rows([j for j, _ in sub], [r for _, r in sub]):
            coll = sum(r["collision"] for r in group)
            ok = [r for r in group if r["reached"]]
            nominal = v * common.KTS
            rows.append([label, f"{v:g} kts", len(group), sum(r["reached"] for r in group), coll, _statuses(group),
                         float(np.mean([r["mean_ground_speed_mps"] for r in ok]) / nominal) if ok else math.nan,
                         float(min((r["min_speed_mps"] for r in group if r["min_speed_mps"] is not None),
                                   default=math.nan)),
                         sum(r["backup"] for r in group),
                         float(np.mean([r["agl_mean_m"] for r in group])), float(max(r["agl_max_m"] for r in group)),
                         float(min(r["min_clearance_m"] for r in group)), float(max(r["xt_max_m"] for r in group)),
                         _met(coll == 0)])
    md += [common.md_table(["world", "speed", "flights", "reached", "collisions", "outcomes",
                            "ground speed / nominal (reached)", "least commanded speed m/s", "backups",
                            "mean|AGL| m (mean)", "max|AGL| m (worst)", "min clearance m",
                            "max cross-track m", "0 collisions"], rows, fmt="{:.3g}", align="llrrrlrrrrrrrl"), ""]
    bad = [(j, r) for j, r in zip(jobs, rs) if not r["reached"]]
    if bad:
        md += ["Flights that did not reach the goal:", ""]
        md += [f"- `{j['key']}` (wind from {r['wind_from_deg']:.0f}°): {r['message']}" if r["wind_from_deg"]
               is not None else f"- `{j['key']}`: {r['message']}" for j, r in bad]
        md += [""]
    return md


def _part_sweep(jobs, rs, out_dir) -> list[str]:
    seeds = _seeds([j for j in jobs if j["world"]["preset"] != "calm"])
    md = ["### 3. Intensity × speed", "",
          f"Each preset with its own mean wind (calm 0; light / moderate / severe W20 = 15 / 30 / 45 kt) and "
          f"truth vehicle (±10 %; calm: the model's), seeds {seeds}"
          " (calm is one flight: it has no random part).  Control activity: RMS rate of the commanded cyclic "
          "(θ_R, θ_P) and main-rotor thrust over the flight, and the cyclic's standard deviation; the ratio to calm "
          "at the same speed in brackets.", ""]
    speeds = sorted({j["speed_kts"] for j in jobs})
    rows, stats = [], {}
    for name in SWEEP_PRESETS:
        for v in speeds:
            group = [r for j, r in zip(jobs, rs) if j["world"]["preset"] == name and j["speed_kts"] == v]
            if not group:
                continue
            cyc_rate = np.degrees(np.mean([math.hypot(r["control_rate_rms"][1], r["control_rate_rms"][2])
                                           for r in group]))
            cyc_std = np.degrees(np.mean([math.hypot(r["control_std"][1], r["control_std"][2]) for r in group]))
            thr_rate = float(np.mean([r["control_rate_rms"][0] for r in group]))
            stats[(name, v)] = {"agl": float(np.mean([r["agl_mean_m"] for r in group])),
                                "agl_max": float(max(r["agl_max_m"] for r in group)),
                                "clear": float(min(r["min_clearance_m"] for r in group)),
                                "cyc_rate": float(cyc_rate), "cyc_std": float(cyc_std), "thr_rate": thr_rate}
    for (name, v), st in stats.items():
        calm = stats.get(("calm", v))
        group = [r for j, r in zip(jobs, rs) if j["world"]["preset"] == name and j["speed_kts"] == v]

        def rel(key, st=st, calm=None if name == "calm" else calm):
            return f"{st[key]:.3g}" + ("" if calm is None else f" ({st[key] / calm[key]:.1f}×)")

        rows.append([name, f"{v:g} kts", len(group), sum(r["reached"] for r in group),
                     sum(r["collision"] for r in group), rel("agl"), f"{st['agl_max']:.3g}", f"{st['clear']:.3g}",
                     rel("cyc_rate"), rel("cyc_std"), rel("thr_rate")])
    md += [common.md_table(["preset", "speed", "flights", "reached", "collisions", "mean|AGL| m (mean)",
                            "max|AGL| m (worst)", "min clearance m", "cyclic rate RMS °/s", "cyclic std °",
                            "thrust rate RMS m/s³"], rows, align="llrrrrrrrrr"), ""]
    bad = [(j, r) for j, r in zip(jobs, rs) if not r["reached"]]
    if bad:
        md += ["Flights that did not reach the goal:", ""] + [f"- `{j['key']}`: {r['message']}" for j, r in bad] + [""]
    fig, ax = common.figure(10, 4.2, nrows=1, ncols=3)
    x = np.arange(len(SWEEP_PRESETS))
    for v in speeds:
        for a, key in zip(ax[0], ("agl", "agl_max", "cyc_rate")):
            a.plot(x, [stats.get((p, v), {}).get(key, math.nan) for p in SWEEP_PRESETS], "o-", label=f"{v:g} kts")
    for a, lab in zip(ax[0], ("mean |AGL error| (m)", "worst max |AGL error| (m)", "cyclic rate RMS (°/s)")):
        a.set_xticks(x, SWEEP_PRESETS)
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
    ax[0, 0].axhline(TARGET_AGL_MEAN_M, color="k", ls="--", lw=1)
    ax[0, 1].axhline(TARGET_AGL_MAX_M, color="k", ls="--", lw=1)
    ax[0, 0].legend(fontsize=8)
    md += [f"![sweep]({common.save(fig, out_dir / 'world_sweep.png')})", ""]
    return md


def _part_nav(parts, res, out_dir, quick) -> list[str]:
    md = ["### 4. The estimator: consistency and a GNSS outage", ""]
    long = [(j, r) for j, r in zip(parts["accept"], res["accept"]) if r["nees"]]
    if long:
        v_long = min(j["speed_kts"] for j, _ in long)
        long = [(j, r) for j, r in long if j["speed_kts"] == v_long]
        c = nees_consistency([r["nees"]["samples"] for _, r in long])
        rows = []
        for (j, r), (flo, fhi) in zip(long, c["flight_bands"]):
            smp = r["nees"]["samples"]
            lo, hi = nees_band(len(smp))
            m = float(np.mean(smp))
            rows.append([j["world"]["seed"], f"{r['sim_time_s']:.0f}", len(smp), m, f"[{lo:.2f}, {hi:.2f}]",
                         "inside" if lo <= m <= hi else ("above" if m > hi else "below"),
                         r["nees"]["all_rows_mean"], r["nees"]["lag_corr"], f"[{flo:.2f}, {fhi:.2f}]",
                         "inside" if flo <= m <= fhi else ("above" if m > fhi else "below")])
        lo, hi = nees_band(c["samples"])
        inside = sum(row[5] == "inside" for row in rows)
        inside_tau = sum(row[9] == "inside" for row in rows)
        pm, (blo, bhi), pt, st = c["mean"], c["band"], c["per_time"], c["seed_t"]
        wlo, whi = c["window_band"]
        md += [f"NEES of the 9 errors (position, velocity, attitude) on the flights of part 1 at {v_long:g} kts "
               f"(the longest), at t = {NEES_FROM_S:g}, {NEES_FROM_S + NEES_EVERY_S:g}, … s ({NEES_EVERY_S:g} s "
               "apart, t = 0 — the aligned filter's first estimate — left out).  A consistent filter's NEES is a "
               "χ²(9) draw; the mean of N *independent* draws lies in the 95 % band χ²(9N)/N.  Samples 5 s apart "
               "are not independent, so N samples carry the information of N/τ independent ones, τ their "
               "integrated autocorrelation time (1 for independent samples).  Measured by batch means, each flight "
               f"a batch (τ = k·Var(flight means)/Var(samples), every lag inside a flight counted): **τ = "
               f"{c['tau_batch']:.2f} samples** ({c['tau_batch'] * NEES_EVERY_S:.0f} s; "
               f"±{100 * math.sqrt(2 / max(len(rows) - 1, 1)):.0f} % 1σ from {len(rows)} flights).  Sokal's "
               "windowed estimate (`emcee.autocorr.integrated_time`, c = 5; "
               f"earlier reports' τ) gives {c['tau_window']:.2f}: its window stops at ≈ 5τ and misses the slow "
               "tail of the attitude errors, whose correlation lasts minutes (the second table below).  "
               "The mean over every row (20 Hz, what `summary[\"estimation\"][\"mean_nees\"]` reports) is shown "
               "too, but has no band of its own.", "",
               f"Pooled over the {len(rows)} flights: mean NEES **{pm:.2f}** from {c['samples']} samples.", "",
               f"- against the band of N/τ = {c['n_eff']:.0f} independent samples: [{blo:.2f}, {bhi:.2f}]: "
               f"**{'inside' if blo <= pm <= bhi else 'outside'}**; {inside_tau} of {len(rows)} flights inside "
               "their own (N/τ) band (a consistent filter: ≈ 95 %);",
               f"- with Sokal's τ = {c['tau_window']:.2f} instead (N/τ = {c['samples'] / c['tau_window']:.0f}): "
               f"[{wlo:.2f}, {whi:.2f}]: {'inside' if wlo <= pm <= whi else 'outside'};",
               f"- assuming only that the seeds are independent (the t interval of the {len(rows)} flights' means): "
               f"[{st['ci'][0]:.2f}, {st['ci'][1]:.2f}], p = {st['p']:.2f} for a true mean of 9;",
               f"- the across-flight mean at each of the {pt['times']} sample times (Bar-Shalom, Li & Kirubarajan "
               f"2001, §5.4) against χ²(9·{len(rows)})/{len(rows)} = [{pt['band'][0]:.2f}, {pt['band'][1]:.2f}]: "
               f"inside at {100 * pt['inside']:.1f} % of the times, above at {100 * pt['above']:.1f} %, below at "
               f"{100 * pt['below']:.1f} % (consistent: 95 / 2.5 / 2.5 %; the times are as correlated as the "
               "samples, so this fraction is uncertain by far more than a binomial count's);",
               f"- the band that takes the samples as independent: [{lo:.2f}, {hi:.2f}] "
               f"— {inside} of {len(rows)} flights inside theirs.", "",
               common.md_table(["seed", "flight s", "samples N", "mean NEES", "band, N independent", "",
                                "mean NEES, every row", "NEES lag-5 s correlation", "band, N/τ", ""], rows,
                               fmt="{:.3g}", align="rrrrllrrll"), ""]
        comp = [r["nees"].get("components") for _, r in long]
        if all(comp):
            from noe.world.navigation import ERROR_NAMES

            crow = []
            for name in ERROR_NAMES:
                v = np.array([d[name]["msq"] for d in comp])
                half_c = t_half_width(v)
                lags = np.array([d[name]["corr"] for d in comp]).T  # (lag, flight); NaN past a flight's length
                corr = [float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else math.nan for v in lags]
                crow.append([name, float(v.mean()), f"[{v.mean() - half_c:.2f}, {v.mean() + half_c:.2f}]",
                             float(v.min()), float(v.max()), *corr])
            md += ["Each error against its own 1σ: the mean of (error / filter 1σ)² over each flight's rows from "
                   f"t = {NEES_FROM_S:g} s (a consistent filter: 1), over the {len(comp)} flights, with the t "
                   "interval of the flights' values (the seeds independent), and the correlation of error/σ after "
                   "a lag (averaged over the flights).  An error that holds for minutes is only a few independent "
                   "draws per flight, and its (err/σ)² spreads over the seeds accordingly.", "",
                   common.md_table(["error", "mean (err/σ)²", "95 % t interval", "least flight", "largest flight"]
                                   + [f"correlation after {lag:g} s" for lag in COMPONENT_LAGS_S],
                                   crow, fmt="{:.3g}", align="lrlrr" + "r" * len(COMPONENT_LAGS_S)), ""]
        nis = {}
        for _, r in long:
            for name, st in r["estimation"]["updates"].items():
                d = nis.setdefault(name, [0, 0, 0.0])
                d[0] += st["accepted"]
                d[1] += st["rejected"]
                d[2] += st["mean_nis"] * st["accepted"] if st["accepted"] else 0.0
        md += ["The updates over the same flights (mean NIS of the accepted ones; a consistent update: its "
               "dimension):", "",
               common.md_table(["update", "dimension", "accepted", "rejected by the gate", "mean NIS"],
                               [[k, 3 if k.startswith("gnss") else (2 if k == "aero" else 1), d[0], d[1],
                                 d[2] / d[0] if d[0] else math.nan] for k, d in nis.items()], align="lrrrr"), ""]
    outs = [(j, r) for j, r in zip(parts["outage"], res["outage"])]
    if outs:
        t0, t1 = outs[0][0]["world"]["gnss_outages"][0]
        rows = []
        for j, r in outs:
            o = r["outage"]
            rows.append([j["world"]["seed"], f"{j['speed_kts']:g} kts", r["status"],
                         o["eh_before_rms_m"] if o else math.nan, o["eh_max_m"] if o else math.nan,
                         o["eh_end_m"] if o else math.nan, o["sd_max_m"] if o else math.nan,
                         o["eh_over_sd_max"] if o else math.nan, o["agl_err_max_m"] if o else math.nan,
                         o["eh_after_max_m"] if o else math.nan, r["agl_mean_m"], r["agl_max_m"]])
        md += [f"GNSS off from {t0:g} to {t1:g} s (`gnss_outages = [[{t0:g}, {t1:g}]]`), part 1's world, seeds "
               f"{_seeds([j for j, _ in outs])}: the filter dead-reckons on the IMU with the radar altimeter, baro and "
               "magnetometer.  Horizontal error ‖(err_n, err_e)‖ of the estimate; the filter's own 1σ "
               "‖(sd_n, sd_e)‖.", "",
               common.md_table(["seed", "speed", "outcome", "horiz. error before (5 s RMS) m", "max during m",
                                "at the end m", "filter 1σ max m", "max error / 1σ", "max AGL est. error during m",
                                "max horiz. error 5–10 s after m", "mean|AGL| m", "max|AGL| m"],
                               rows, fmt="{:.3g}", align="rllrrrrrrrrr"), ""]
        fig, ax = common.figure(8, 4)
        for j, r in outs:
            if r["outage"]:
                s = r["outage"]["series"]
                line, = ax[0, 0].plot(s["t"], s["eh"], label=f"seed {j['world']['seed']}")
                ax[0, 0].plot(s["t"], 3.0 * np.asarray(s["sd"]), ls=":", color=line.get_color())
        ax[0, 0].axvspan(t0, t1, color="0.9", label="GNSS off")
        ax[0, 0].set_xlabel("t (s)")
        ax[0, 0].set_ylabel("horizontal estimate error (m); dotted: filter 3σ")
        ax[0, 0].grid(alpha=0.3)
        ax[0, 0].legend(fontsize=8)
        md += [f"![outage]({common.save(fig, out_dir / 'world_outage.png')})", ""]
    return md


def _part_ablation(jobs, rs, accept_rs, accept_jobs) -> list[str]:
    seeds = _seeds(jobs)
    span = jobs[0].get("time_limit_s")
    md = ["### 5. What drives the AGL error and the control activity", "",
          f"Part 1's world at {ABLATION_SPEED_KTS:g} kts, seeds {seeds}, "
          + (f"the first {span:g} s of the route" if span else "the quick route")
          + ", perfect navigation, with pieces of the truth plant taken out.  'update-rate share': the share of the "
          "cyclic's variance (after 20 s) at the MPC's update rate (2 Hz) and its harmonics — a re-planning "
          "sawtooth: each update's plan, predicted with the model, leaves the vehicle, and the next update corrects "
          "it with a step.", ""]
    rows = []
    for name, remove in ABLATIONS.items():
        group = [r for j, r in zip(jobs, rs) if j["ablation"] == list(remove)]
        rows.append([name, len(group), float(np.mean([r["agl_mean_m"] for r in group])),
                     float(max(r["agl_max_m"] for r in group)), float(min(r["min_clearance_m"] for r in group)),
                     float(np.degrees(np.mean([math.hypot(*r["control_rate_rms"][1:3]) for r in group]))),
                     float(np.degrees(np.mean([math.hypot(*r["control_std"][1:3]) for r in group]))),
                     float(np.mean([r["cyclic_update_share"] for r in group]))])
    md += [common.md_table(["truth plant", "flights", "mean|AGL| m (mean)", "max|AGL| m (worst)", "min clearance m",
                            "cyclic rate RMS °/s", "cyclic std °", "update-rate share"], rows, align="lrrrrrrr"), ""]
    return md


def _summary(parts, res) -> list[str]:
    """The findings in a few lines, each from the numbers of the sections below."""
    md = ["### Summary", ""]
    accept = [(v, group, "") for v, group in _speed_rows(parts["accept"], res["accept"])]
    accept += [(v, group, ", entered on the path") for v, group in _speed_rows(parts["accept_on_path"],
                                                                                res["accept_on_path"])]
    for v, group, how in accept:
        n = len(group)
        means = np.array([r["agl_mean_m"] for r in group])
        maxes = np.array([r["agl_max_m"] for r in group])
        at = np.array([r["agl_max_t_s"] for r in group])
        late = np.array([r["agl_max_after_start_m"] for r in group])
        over = maxes > TARGET_AGL_MAX_M
        line = (f"- **Targets, {v:g} kts{how}** (moderate, 5 m/s, ±10 %, {n} seeds): "
                f"{sum(r['collision'] for r in group)} collisions ({_met(not any(r['collision'] for r in group))}); "
                f"{sum(r['reached'] for r in group)}/{n} reached ({_met(all(r['reached'] for r in group))}); "
                f"worst mean |AGL error| {np.max(means):.3f} m ≤ {TARGET_AGL_MEAN_M:g} "
                f"({_met(bool(np.max(means) <= TARGET_AGL_MEAN_M))}); worst max |AGL error| {np.max(maxes):.3f} m ≤ "
                f"{TARGET_AGL_MAX_M:g} ({_met(not over.any())})")
        if over.any():
            line += (f": {int(over.sum())} of {n} flights above, {int(np.sum(over & (at < START_S)))} of them in the "
                     f"first {START_S:g} s; from {START_S:g} s on the worst is "
                     f"{np.max(late):.3f} m ({int(np.sum(late > TARGET_AGL_MAX_M))} flights above)")
        md.append(line + ".")
    for label, world in SEVERE_WORLDS.items():
        pairs = [(j, r) for j, r in zip(parts["severe"], res["severe"])
                 if {k: v for k, v in j["world"].items() if k != "seed"} == world]
        sub = [r for _, r in pairs]
        speeds = " and ".join(f"{v:g}" for v in sorted({j["speed_kts"] for j, _ in pairs}))
        coll = sum(r["collision"] for r in sub)
        md.append(f"- **{label}** ({len(sub)} flights at {speeds} kts): {coll} collisions ({_met(coll == 0)}); "
                  f"{sum(r['reached'] for r in sub)} reached; outcomes: {_statuses(sub)}.")
    long = [r for j, r in zip(parts["accept"], res["accept"]) if r["nees"]
            and j["speed_kts"] == min(jj["speed_kts"] for jj in parts["accept"])]
    if long:
        c = nees_consistency([r["nees"]["samples"] for r in long])
        pm, (lo, hi), pt = c["mean"], c["band"], c["per_time"]
        wlo, whi = c["window_band"]
        md.append(f"- **Filter consistency**: mean NEES {pm:.2f} over {c['samples']} samples 5 s apart on "
                  f"{len(long)} flights; 95 % band of N/τ = {c['n_eff']:.0f} independent samples (τ = "
                  f"{c['tau']:.2f} by batch means; Sokal's window: {c['tau_window']:.2f}) [{lo:.2f}, {hi:.2f}]: "
                  f"{'inside' if lo <= pm <= hi else 'outside'} ({'inside' if wlo <= pm <= whi else 'outside'} "
                  f"[{wlo:.2f}, {whi:.2f}] with Sokal's τ); the seeds' t interval [{c['seed_t']['ci'][0]:.2f}, "
                  f"{c['seed_t']['ci'][1]:.2f}]; the across-flight mean inside its band at "
                  f"{100 * pt['inside']:.1f} % of the times (95 % expected; above at {100 * pt['above']:.1f} %).")
    outs = res["outage"]
    if outs and all(r["outage"] for r in outs):
        md.append(f"- **GNSS outage** ({len(outs)} flights): {sum(r['reached'] for r in outs)} reached; horizontal "
                  f"estimate error during the 10 s at most {max(r['outage']['eh_max_m'] for r in outs):.2f} m "
                  f"(≤ {max(r['outage']['eh_over_sd_max'] for r in outs):.2f} of the filter's 1σ).")
    return md + [""]

"""Shared pieces of the thesis studies: Mt. Adams terrain, one flight as a sweep job, tables, figures.

A flight job is a JSON dict (``key`` plus what to fly); ``fly`` is the
module-level function ``noe.studies.sweep.run_sweep`` calls in its workers:

    {"key": ..., "terrain": {"kind": "adams", "n": [lo, hi], "e": [lo, hi]} | {"kind": "ramp", "slope_deg": s}
                            | {"kind": "flat", "height_m": h},
     "start": [n, e], "goal": [n, e], "speed_mps": v,
     "mpc": {MPCConfig fields; "basis": [family, count]},  "controller": "basis" | "standard" | "lqr",
     "reference": None | {"kind": "hold", "dh_m": 1.0, "psi_deg": 90.0},   "time_limit_s": T}

The studies reproduce the thesis, so they fly its form (:data:`THESIS_FORM`:
the plan predicted and flown open-loop, the straight line redrawn from the
vehicle at every update) unless a job's ``mpc`` says otherwise; noe's own
defaults (the pre-stabilised MPC, the route line) are what ``noe fly`` flies.

It returns the run's status, message and summary, and the time series
sampled at the MPC updates (for figures).  Each worker keeps the terrains it
has loaded (``functools.lru_cache``).
"""

from __future__ import annotations

import csv
import functools
import hashlib
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from noe.control import BasisSpec, MPCConfig, StandardMPC
from noe.control.mpc import THESIS_FORM
from noe.errors import ConfigError
from noe.guidance.reference import ReferenceHorizon, StraightLineReference
from noe.sim import Route, initial_state, run_closed_loop
from noe.terrain import embedded_dem_paths
from noe.units import KNOT_MPS
from noe.vehicle import HelicopterParams, State

REPO = Path(__file__).resolve().parents[3]
KTS = KNOT_MPS  # m/s per knot


def adams_tile() -> Path:
    """Path of the Mt. Adams DTED0 tile w122/n46.dt0, embedded in the package (``embedded:mt_adams``)."""
    return next(p for p in embedded_dem_paths("embedded:mt_adams") if p.name == "n46.dt0")


@functools.lru_cache(maxsize=1)
def adams_summit() -> tuple[float, float, float]:
    """(lat, lon, elevation) of the highest DTED0 post within 0.1° of Mt. Adams (46.202 N, 121.490 W)."""
    from noe.terrain import read_dem

    dem = read_dem([str(adams_tile())])
    lat, lon = dem.post_y(), dem.post_x()
    rows = np.flatnonzero(np.abs(lat - 46.202) < 0.1)
    cols = np.flatnonzero(np.abs(lon + 121.490) < 0.1)
    sub = dem.elevation[np.ix_(rows, cols)]
    i, j = np.unravel_index(np.argmax(sub), sub.shape)
    return float(lat[rows[i]]), float(lon[cols[j]]), float(sub[i, j])


@functools.lru_cache(maxsize=1)
def adams_frame():
    """The local frame of every Mt. Adams study: origin at the summit post."""
    from noe.terrain import LocalFrame

    lat, lon, _ = adams_summit()
    return LocalFrame(lat, lon)


@functools.lru_cache(maxsize=8)
def adams_terrain(n_range: tuple[float, float], e_range: tuple[float, float], spacing_m: float = 25.0):
    """Mt. Adams resampled to the local 25 m bicubic grid over n_range × e_range (m from the summit)."""
    from noe.terrain import load_terrain

    return load_terrain([str(adams_tile())], adams_frame(), n_range, e_range, spacing_m=spacing_m)


def make_terrain(spec: dict):
    """A terrain surface from a job's ``terrain`` entry."""
    from noe.terrain import Flat, Ramp

    kind = spec["kind"]
    if kind == "adams":
        return adams_terrain(tuple(spec["n"]), tuple(spec["e"]))
    if kind == "ramp":
        return Ramp(math.radians(spec["slope_deg"]), uphill_heading_rad=math.radians(spec.get("uphill_deg", 0.0)),
                    height_m=spec.get("height_m", 1000.0), bounds=(-2e4, 2e4, -2e4, 2e4))
    if kind == "flat":
        return Flat(spec.get("height_m", 0.0), bounds=(-2e4, 2e4, -2e4, 2e4))
    raise ConfigError(f"unknown terrain kind {kind!r}")


def mpc_config(spec: dict | None) -> MPCConfig:
    """MPCConfig from a job's ``mpc`` entry over the thesis' form (unknown keys are an error)."""
    spec = {**THESIS_FORM, **(spec or {})}
    basis = spec.pop("basis", None)
    for name in ("q_weights", "r_weights"):
        if name in spec:
            spec[name] = tuple(spec[name])
    cfg = MPCConfig(**spec)
    if basis is not None:
        family, count = basis
        cfg = replace(cfg, basis=BasisSpec(family, int(count)))
    return cfg


class HoldReference:
    """Constant X, Y, Ψ references and a step in altitude (thesis Figs. 4-14 and 5-8).

    Position held at the start point; altitude = start altitude + ``dh_m``;
    heading ``psi_rad``.  Used with a hover start so 'hold position' is a
    meaningful command.
    """

    def __init__(self, n: float, e: float, h: float, psi: float, terrain):
        self.n, self.e, self.h, self.psi, self.terrain = n, e, h, psi, terrain

    def sample(self, position_ne, n_steps: int, dt: float) -> ReferenceHorizon:
        k = n_steps + 1
        ground = np.full(k, float(self.terrain.elevation(self.n, self.e)))
        return ReferenceHorizon(n=np.full(k, self.n), e=np.full(k, self.e), h=np.full(k, self.h),
                                psi=np.full(k, self.psi), terrain=ground)


OSQP_MAX_VARS = 300


class FallbackSolver:
    """DAQP first; when it stops without an answer (iteration limit, failed setup — not infeasibility)
    the same QP goes to the next solver.  A workaround for DAQP stalling on some tent and 804-variable
    problems (see the bases study); ``fallbacks`` counts how often it was needed."""

    def __init__(self, names=("daqp", "piqp", "osqp")):
        from noe.control import make_solver

        self.solvers = [make_solver(n) for n in names]
        self.fallbacks = 0

    def solve(self, H, g, A, lower, upper, *args, **kw):
        from noe.control import QPStatus

        sol = self.solvers[0].solve(H, g, A, lower, upper, *args, **kw)
        for other in self.solvers[1:]:
            if sol.status in (QPStatus.OPTIMAL, QPStatus.INFEASIBLE):
                break
            if other.name == "osqp" and H.shape[0] > OSQP_MAX_VARS:
                continue  # OSQP takes seconds on the 804-variable condensed QP (docs/architecture.md)
            self.fallbacks += 1
            try:
                sol2 = other.solve(H, g, A, lower, upper, *args, **kw)
            except Exception:  # noqa: BLE001 — an adapter that raises (OSQP setup error 4 seen) keeps the first answer
                continue
            sol2.solve_time_s += sol.solve_time_s
            sol = sol2
        return sol


SERIES_EVERY = 10  # control steps between stored time-series samples (0.5 s)


def fly(job: dict) -> dict:
    """One closed-loop flight described by ``job`` (see the module docstring)."""
    from noe.control.lqr import LQRTracker
    from noe.vehicle import trim_hover

    params = HelicopterParams()
    terrain = make_terrain(job["terrain"])
    cfg = mpc_config(job.get("mpc"))
    route = Route(tuple(job["start"]), tuple(job["goal"]), float(job["speed_mps"]),
                  capture_radius_m=float(job.get("capture_radius_m", 10.0)))
    x0, u_trim = initial_state(terrain, route, params)
    reference = None
    ref_spec = job.get("reference")
    if ref_spec is not None and ref_spec["kind"] == "hold":
        xh, u_trim = trim_hover(params, heading_rad=math.radians(ref_spec.get("psi0_deg", 0.0)))
        x0 = np.array(xh, float)
        x0[State.N], x0[State.E] = route.start_ne
        x0[State.D] = -(float(terrain.elevation(*route.start_ne)) + route.agl_m)
        reference = HoldReference(route.start_ne[0], route.start_ne[1], -x0[State.D] + ref_spec["dh_m"],
                                  math.radians(ref_spec["psi_deg"]), terrain)
    kind = job.get("controller", "basis")
    from noe.control import BasisMPC

    solver = FallbackSolver()
    if kind == "standard":
        controller = StandardMPC(params, terrain, u_trim, cfg, solver=solver)
    elif kind == "basis":
        controller = BasisMPC(params, terrain, u_trim, cfg, solver=solver)
    elif kind == "lqr":
        controller = LQRTracker(params, route.speed_mps, route.heading_rad, cfg)
    else:
        raise ConfigError(f"unknown controller {kind!r}")
    if reference is None:  # the thesis' line, redrawn from the vehicle at every update
        reference = StraightLineReference(terrain, route.goal_ne, route.speed_mps, route.agl_m)
    result = run_closed_loop(terrain, route, params=params, controller=controller, reference=reference, x0=x0,
                             time_limit_s=job.get("time_limit_s"))
    x, t = result.x, result.t
    idx = np.arange(0, len(t), SERIES_EVERY)
    err = np.column_stack([x[:, State.N], x[:, State.E], -x[:, State.D], x[:, State.PSI]]) - result.ref
    err[:, 3] = (err[:, 3] + math.pi) % (2 * math.pi) - math.pi
    series = {
        "t": t[idx], "n": x[idx, State.N], "e": x[idx, State.E], "h": -x[idx, State.D],
        "psi": x[idx, State.PSI], "terrain": result.terrain[idx], "ref_h": result.ref[idx, 2],
        "err_n": err[idx, 0], "err_e": err[idx, 1], "err_h": err[idx, 2], "err_psi": err[idx, 3],
    }
    mpc = result.mpc
    summary = dict(result.summary)
    summary["tracking_error_min"] = dict(zip(("n_m", "e_m", "h_m", "psi_rad"), map(float, err.min(axis=0))))
    summary["tracking_error_signed_max"] = dict(zip(("n_m", "e_m", "h_m", "psi_rad"), map(float, err.max(axis=0))))
    return {
        "status": result.status.value, "ok": bool(result.status.ok), "message": result.message,
        "summary": summary,
        "qp_ms_mean": float(np.nanmean(mpc["qp_ms"])) if len(mpc["qp_ms"]) else math.nan,
        "iteration_ms_mean": float(np.nanmean(mpc["iteration_ms"])) if len(mpc["iteration_ms"]) else math.nan,
        "qp_ms": [float(v) for v in mpc["qp_ms"]],
        "end_ne": [float(x[-1, State.N]), float(x[-1, State.E])],
        "solver_fallbacks": solver.fallbacks,
        "series": {k: [float(v) for v in np.asarray(a)] for k, a in series.items()},
    }


# ---------------------------------------------------------------- output helpers


def write_csv(path: Path, header: list[str], rows: list[list]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in r])
    return path


def md_cell(v, fmt: str = "{:.3g}") -> str:
    """One markdown table cell: floats through ``fmt`` (NaN as '–'), ``|`` escaped as ``\\|``
    (else it splits the cell), line breaks as spaces (else they end the table)."""
    if isinstance(v, float):
        text = "–" if math.isnan(v) else fmt.format(v)
    else:
        text = str(v)
    return " ".join(text.replace("|", "\\|").split())


def md_table(header: list[str], rows: list[list], fmt: str = "{:.3g}", align: str | None = None) -> str:
    """A GFM table: header, delimiter and every row with the same number of cells (ValueError otherwise).

    ``align``: one letter per column, ``l`` (left, the default) or ``r`` (right), e.g. ``"lrrr"``."""
    for i, r in enumerate(rows):
        if len(r) != len(header):
            raise ValueError(f"markdown table row {i} has {len(r)} cells for {len(header)} header cells")
    align = align or "l" * len(header)
    if len(align) != len(header) or set(align) - {"l", "r"}:
        raise ValueError(f"align must be one of l/r per column ({len(header)} cells), got {align!r}")

    def line(cells):
        return "| " + " | ".join(md_cell(v, fmt) for v in cells) + " |"

    delimiter = "|" + "".join("---:|" if a == "r" else "---|" for a in align)
    return "\n".join([line(header), delimiter] + [line(r) for r in rows])


def figure(width: float = 8.0, height: float = 4.5, nrows: int = 1, ncols: int = 1, **kw):
    """A matplotlib Figure (OO API, Agg canvas) and its axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def save(fig, path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path.name


STUDY_CODE_EXCLUDE = ("cli", "bench", "plots")
"""Packages of src/noe whose code does not change what a study flies (the studies' own code does)."""


@functools.lru_cache(maxsize=4)
def code_fingerprint(exclude: tuple[str, ...] = STUDY_CODE_EXCLUDE) -> str:
    """sha256 (12 hex) of every .py under src/noe outside the ``exclude`` packages."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root)
        if rel.parts[0] in exclude:
            continue
        h.update(str(rel).encode() + b"\0" + p.read_bytes())
    return h.hexdigest()[:12]


FLIGHT_CODE_EXCLUDE = ("cli", "bench", "plots", "studies")
"""Packages of src/noe whose code does not change what a flight does (the robustness grid's cache, campaign folders)."""


def flight_code_fingerprint() -> str:
    """sha256 (12 hex) of the flight code: every .py under src/noe but the CLI, benchmarks, plots and studies."""
    return code_fingerprint(FLIGHT_CODE_EXCLUDE)


def cache_dir(out_dir: Path, name: str, quick: bool) -> Path:
    """Where a study's finished flights live (resumable sweeps; not part of the report), one folder
    per version of the flight code: a study re-run after a code change flies again instead of
    reusing flights of the old code."""
    return out_dir / ".cache" / (name + ("-quick" if quick else "")) / code_fingerprint()


def kts(v_mps: float) -> float:
    return v_mps / KTS

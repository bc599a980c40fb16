"""A flight's result as data: time series, MPC log, status, settings; saves and loads.

Files written by ``RunResult.save(dir)``:

- ``trajectory.csv`` one row per control step: time, the 12 states, the 4
  controls applied from that time on, the reference in force [n, e, h, ψ],
  terrain under the vehicle, AGL, altitude floor in force, geodetic position;
  for a run with navigation (sensors + estimator, ``noe.world.navigation``)
  also ``est_<state>``: the estimate the controller read (the states are the truth); for a run whose
  map is not the truth (``noe.terrain.truth``; ``terrain`` is then the truth) also ``map_terrain``, the
  planning map under the vehicle, and with the LIDAR ``fused_terrain``, the fused map under it as it
  stood at that time (what the vehicle planned on), m MSL, NaN off the map.
- ``navigation.csv`` (runs with navigation) the estimator's log, one row per
  control step after the start (``noe.world.navigation.LOG_COLUMNS``: errors,
  1σ, wind and bias estimates, NEES, NIS).
- ``mpc.csv``        one row per MPC update: time, QP status, iterations,
  QP and whole-iteration time (ms), horizon cost, active constraints, the
  supervisor's intervention ("", "relinearised", "backup", "resumed";
  ``noe.control.supervisor``), the input-disturbance estimate the update
  predicted with ``dist_n, dist_e, dist_d`` (NED, m/s²) and ``dist_p, dist_q, dist_r`` (its
  moment part, body angular acceleration, rad/s²; ``noe.control.disturbance``; empty — NaN — for
  a controller without one, and for runs written before the columns existed).
- ``summary.json``   status, metrics (``noe.sim.metrics``) and the settings used.
- ``obstacles.json`` the obstacles that existed (placed geometry in the run's local frame, m;
  ``noe.obstacles.model.obstacle_doc``), only for a run with obstacles — exports, plots and the
  report draw them from it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from noe.obstacles.model import obstacle_doc, obstacle_from_doc
from noe.sim.run_folder import RUN_FORMAT, RunFolder
from noe.sim.status import RunStatus
from noe.vehicle import Control, State

STATE_COLUMNS = [s.name.lower() for s in State]
CONTROL_COLUMNS = [c.name.lower() for c in Control]
REF_COLUMNS = ["ref_n", "ref_e", "ref_h", "ref_psi"]
TRAJECTORY_COLUMNS = (
    ["t"] + STATE_COLUMNS + CONTROL_COLUMNS + REF_COLUMNS + ["terrain", "agl", "floor", "lat", "lon"]
)
EST_COLUMNS = [f"est_{c}" for c in STATE_COLUMNS]
TERRAIN_COLUMNS = ("map_terrain", "fused_terrain")
"""Optional trajectory columns of a run with a truth terrain (module docstring), named as the RunResult fields."""
MPC_COLUMNS = ["t", "status", "qp_iterations", "qp_ms", "iteration_ms", "cost", "n_active", "intervention",
               "dist_n", "dist_e", "dist_d", "dist_p", "dist_q", "dist_r"]
MPC_TEXT_COLUMNS = ("status", "intervention")
MPC_DEFAULTS = {"intervention": ""}
"""Value of a column a run written before it existed holds (``RunResult.load``)."""


@dataclass
class RunResult:
    """Everything a plot or a report needs about one flight (SI units)."""

    t: np.ndarray  # (T,) s
    x: np.ndarray  # (T, 12) states
    u: np.ndarray  # (T, 4) controls applied from t[i] to t[i+1] (last row repeats)
    ref: np.ndarray  # (T, 4) reference in force [n, e, h, ψ]
    terrain: np.ndarray  # (T,) m MSL under the vehicle
    floor: np.ndarray  # (T,) altitude floor in force, m MSL
    latlon: np.ndarray  # (T, 2) geodetic position, deg
    mpc: dict[str, np.ndarray]  # columns of MPC_COLUMNS, one entry per update
    status: RunStatus
    message: str
    settings: dict
    route: dict  # start/goal in local and geodetic coordinates, capture radius
    summary: dict = field(default_factory=dict)
    obstacles: list = field(default_factory=list)  # Cylinder / Wire that existed (placed, local frame)
    x_est: np.ndarray | None = None  # (T, 12) the estimate the controller read (runs with navigation)
    navigation: dict | None = None  # the estimator's log, columns of noe.world.navigation.LOG_COLUMNS
    map_terrain: np.ndarray | None = None  # (T,) m MSL: the planning map under the vehicle (runs with a truth)
    fused_terrain: np.ndarray | None = None  # (T,) m MSL: the fused map under it at that time (with the LIDAR)
    sensing_ms: dict | None = None  # with a truth: "cast", "fusion", "update", "update_cast" times (ms; not saved)

    @property
    def h(self) -> np.ndarray:
        """Altitude above MSL (m)."""
        return -self.x[:, State.D]

    @property
    def agl(self) -> np.ndarray:
        """Height above the terrain (m)."""
        return self.h - self.terrain

    def save(self, out_dir: str | os.PathLike, *, force: bool = False) -> Path:
        """Write the run into ``out_dir`` atomically (see :mod:`noe.sim.run_folder` for what may be replaced)."""
        with RunFolder(out_dir, force=force) as folder:
            self.write_files(folder.staging)
            return folder.commit()

    def write_files(self, folder: Path) -> None:
        """Write trajectory.csv, mpc.csv and summary.json into an existing (staging) folder."""
        folder = Path(folder)
        table = np.column_stack([self.t, self.x, self.u, self.ref, self.terrain, self.agl, self.floor, self.latlon])
        header = list(TRAJECTORY_COLUMNS)
        if self.x_est is not None:
            table, header = np.column_stack([table, self.x_est]), header + EST_COLUMNS
        for name in TERRAIN_COLUMNS:
            if getattr(self, name) is not None:
                table, header = np.column_stack([table, getattr(self, name)]), header + [name]
        np.savetxt(folder / "trajectory.csv", table, delimiter=",", header=",".join(header), comments="", fmt="%.9g")
        if self.navigation:
            names = list(self.navigation)
            np.savetxt(folder / "navigation.csv", np.column_stack([self.navigation[c] for c in names]),
                       delimiter=",", header=",".join(names), comments="", fmt="%.9g")
        with open(folder / "mpc.csv", "w") as fh:
            fh.write(",".join(MPC_COLUMNS) + "\n")
            for i in range(len(self.mpc["t"])):
                row = [self.mpc[c][i] for c in MPC_COLUMNS]
                fh.write(",".join(str(v) if isinstance(v, str) else f"{v:.9g}" for v in row) + "\n")
        doc = {"format": RUN_FORMAT, "status": self.status.value, "message": self.message, **self.summary,
               "route": self.route, "settings": self.settings}
        (folder / "summary.json").write_text(json.dumps(doc, indent=2, sort_keys=False) + "\n")
        if self.obstacles:
            obs = {"frame": "local NED plane of the run (origin: the route's start), m",
                   "obstacles": [obstacle_doc(ob) for ob in self.obstacles]}
            (folder / "obstacles.json").write_text(json.dumps(obs, indent=1) + "\n")

    @classmethod
    def load(cls, out_dir: str | os.PathLike) -> "RunResult":
        """Read a result written by :meth:`save`."""
        out = Path(out_dir)
        doc = json.loads((out / "summary.json").read_text())
        with open(out / "trajectory.csv") as fh:
            names = fh.readline().strip().split(",")
        table = np.atleast_2d(np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1))
        col = {name: i for i, name in enumerate(names)}

        def cols(names):
            return table[:, [col[n] for n in names]]

        mpc = {c: [] for c in MPC_COLUMNS}
        with open(out / "mpc.csv") as fh:
            header = next(fh).rstrip("\n").split(",")  # by name: older runs lack later columns
            rows = 0
            for line in fh:
                rows += 1
                for c, v in zip(header, line.rstrip("\n").split(",")):
                    if c in mpc:
                        mpc[c].append(v if c in MPC_TEXT_COLUMNS else float(v))
        for c in MPC_COLUMNS:
            if c not in header:
                mpc[c] = [MPC_DEFAULTS.get(c, np.nan)] * rows
        mpc = {c: np.array(v) for c, v in mpc.items()}
        summary = {k: v for k, v in doc.items() if k not in ("format", "status", "message", "route", "settings")}
        obstacles = []
        if (out / "obstacles.json").exists():
            obstacles = [obstacle_from_doc(d) for d in json.loads((out / "obstacles.json").read_text())["obstacles"]]
        navigation = None
        if (out / "navigation.csv").exists():
            with open(out / "navigation.csv") as fh:
                nav_names = fh.readline().strip().split(",")
            nav = np.atleast_2d(np.loadtxt(out / "navigation.csv", delimiter=",", skiprows=1))
            navigation = {c: nav[:, i] for i, c in enumerate(nav_names)}
        return cls(
            t=table[:, col["t"]],
            x=cols(STATE_COLUMNS),
            u=cols(CONTROL_COLUMNS),
            ref=cols(REF_COLUMNS),
            terrain=table[:, col["terrain"]],
            floor=table[:, col["floor"]],
            latlon=cols(["lat", "lon"]),
            mpc=mpc,
            status=RunStatus(doc["status"]),
            message=doc["message"],
            settings=doc["settings"],
            route=doc["route"],
            summary=summary,
            obstacles=obstacles,
            x_est=cols(EST_COLUMNS) if all(c in col for c in EST_COLUMNS) else None,
            navigation=navigation,
            **{name: table[:, col[name]] for name in TERRAIN_COLUMNS if name in col},
        )

"""Fly a campaign on Dask, one Parquet part per finished flight, resumable after any kill.

One code path: a ``distributed`` Client — over a ``LocalCluster`` of ``workers`` processes with one
thread each (default: the local cores), or connected to an existing scheduler — gets one future per
unfinished flight (:func:`fly_one`: ``prepare_flight`` + ``fly``, every outcome one flat row) and the
driver takes them ``as_completed``.  Only the driver writes: each row goes to
``<out>/parts/flight-NNNNNN.parquet`` (temp file, fsync, rename), so a finished flight is a complete
file and an unfinished one is nothing.  A restart with the same spec skips the indices that have a
part; ``flights.parquet`` is the parts merged (at the end of every run).

Resume and the flight code: campaign.json records the fingerprint of the flight code that flies into the
folder (``codes``: :func:`noe.studies.common.flight_code_fingerprint`, every .py of src/noe but the CLI,
benchmarks, plots and studies), and the merged table carries the list (``noe.codes``).  A restart whose
code is not among them, with finished flights and flights left to fly, is refused — one table would mix
two versions of the code — unless ``keep_flights`` (``--keep-flights``: keep them, fly the rest, the new
fingerprint appended) or ``force`` (discard them).  A folder with nothing left to fly is merged as it is.

Timeouts (``timeout_s`` of wall time per flight): checked by the flight itself after every MPC update
(status ``timeout``); a flight that stops returning to the loop (a hang in compiled code) is found by a
watchdog polling what each worker executes, cancelled and its worker restarted, after
``timeout_s × 1.5 + 10 s`` (status ``timeout``).  An exception is status ``error`` with its message.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import json
import logging
import math
import os
import shutil
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from noe import __version__
from noe.campaign.spec import Spec, flight
from noe.errors import ConfigError
from noe.studies.common import flight_code_fingerprint

RUN_FORMAT = "noe-campaign-run/1"
TABLE_FORMAT = "noe-campaign/1"
HARD_TIMEOUT_FACTOR, HARD_TIMEOUT_EXTRA_S = 1.5, 10.0
WATCHDOG_POLL_S = 2.0
OUR_FILES = ("campaign.json", "spec.toml", "flights.parquet", "report.md", "report.html", "parts", ".campaign.lock")
"""What a campaign folder holds; ``--force`` removes these and nothing else."""

TEST_HANG_ENV = "NOE_CAMPAIGN_TEST_HANG"
"""Tests only: ``INDEX:SECONDS`` in the workers' environment makes flight INDEX sleep SECONDS on its worker
before it flies — a hang that never returns to the flight's loop, so only the watchdog can end it
(tests/campaign/test_run.py); unset, nothing changes."""

FAILED = ("error", "timeout")
COLLISIONS = ("ground_collision", "obstacle_collision")
TIMING_COLUMNS = ("wall_time_s", "worker", "finished_at", "update_ms_median", "update_ms_p95", "update_ms_max",
                  "qp_ms_p95", "qp_ms_max")
"""Columns that differ between two runs of the same flight (timing, where it ran); all others are equal."""

# name: (arrow type, unit, description)
SETTING_DOCS = {
    "index": (pa.int64(), "", "flight index in the spec (0 … n−1): flight(spec, index) rebuilds it"),
    "case": (pa.int64(), "", "case index: the flights of one case differ only in the controller variant"),
    "leg": (pa.string(), "", "leg label ([[vary.leg]] name, a drawn leg's class-length-number, or base)"),
    "dem": (pa.string(), "", "DEM files or embedded names, ';'-joined"),
    "slope_class": (pa.string(), "", "slope class of the leg (noe.campaign.spec.SLOPE_CLASSES)"),
    "leg_slope_deg": (pa.float64(), "deg", "steepest terrain flight-path angle along the leg"),
    "leg_length_m": (pa.float64(), "m", "start-goal ground distance"),
    "start_lat": (pa.float64(), "deg", "start latitude"), "start_lon": (pa.float64(), "deg", "start longitude"),
    "goal_lat": (pa.float64(), "deg", "goal latitude"), "goal_lon": (pa.float64(), "deg", "goal longitude"),
    "controller": (pa.string(), "", "controller variant ([[vary.controller]] name, or default)"),
    "speed_kts": (pa.float64(), "kts", "nominal speed"), "agl_m": (pa.float64(), "m", "height above ground"),
    "world": (pa.string(), "", "[world] preset"), "world_seed": (pa.int64(), "", "[world] seed"),
    "random_count": (pa.int64(), "", "[obstacles] random_count"),
    "random_seed": (pa.int64(), "", "[obstacles] random_seed"),
    "basis": (pa.string(), "", "[mpc] basis"), "n_basis": (pa.int64(), "", "[mpc] n_basis"),
    "nominal": (pa.string(), "", "[mpc] nominal"), "solver": (pa.string(), "", "[mpc] solver"),
}
RESULT_DOCS = {
    "status": (pa.string(), "", "noe.sim.RunStatus value, or error / timeout"),
    "message": (pa.string(), "", "the status' message (the exception for error)"),
    "ok": (pa.bool_(), "", "reached the goal"),
    "collision": (pa.bool_(), "", "ground or obstacle collision"),
    "non_finite": (pa.bool_(), "", "a non-finite state or control was recorded"),
    "sim_time_s": (pa.float64(), "s", "flight time simulated"),
    "distance_flown_m": (pa.float64(), "m", "3-D path length"),
    "mean_ground_speed_mps": (pa.float64(), "m/s", "horizontal distance / time"),
    "agl_error_mean_abs_m": (pa.float64(), "m", "mean |AGL − AGL reference|"),
    "agl_error_max_abs_m": (pa.float64(), "m", "max |AGL − AGL reference|"),
    "min_clearance_m": (pa.float64(), "m", "least height above the terrain"),
    "cross_track_error_mean_abs_m": (pa.float64(), "m", "mean |distance from the start-goal line|"),
    "cross_track_error_max_abs_m": (pa.float64(), "m", "max |distance from the start-goal line|"),
    "min_obstacle_clearance_m": (pa.float64(), "m", "least obstacle clearance (NaN without obstacles)"),
    "obstacle_count": (pa.int64(), "", "obstacles placed"),
    "mpc_updates": (pa.int64(), "", "MPC updates"),
    "update_ms_median": (pa.float64(), "ms", "MPC update wall time, median"),
    "update_ms_p95": (pa.float64(), "ms", "MPC update wall time, 95th percentile"),
    "update_ms_max": (pa.float64(), "ms", "MPC update wall time, max"),
    "qp_ms_p95": (pa.float64(), "ms", "QP solve time, 95th percentile"),
    "qp_ms_max": (pa.float64(), "ms", "QP solve time, max"),
    "backups": (pa.int64(), "", "times the supervisor's climb-away backup engaged"),
    "backup_s": (pa.float64(), "s", "time flown in backup"),
    "end_lat": (pa.float64(), "deg", "latitude where the flight ended"),
    "end_lon": (pa.float64(), "deg", "longitude where the flight ended"),
    "end_along_m": (pa.float64(), "m", "distance along the start-goal line where the flight ended"),
    "end_n_m": (pa.float64(), "m", "north where the flight ended, in the local frame at its start"),
    "end_e_m": (pa.float64(), "m", "east where the flight ended, in the local frame at its start"),
    "end_agl_m": (pa.float64(), "m", "height above the terrain where the flight ended"),
    "wall_time_s": (pa.float64(), "s", "wall time of prepare + fly on the worker"),
    "worker": (pa.string(), "", "Dask worker address (local: flown in the driver)"),
    "finished_at": (pa.string(), "", "UTC time the row was made (ISO 8601)"),
}
_UNIT_SUFFIX = {"_m": "m", "_s": "s", "_kts": "kts", "_mps": "m/s", "_deg": "deg", "_hz": "Hz"}


class FlightTimeout(Exception):
    """Raised from the flight's progress callback when its wall-time budget is spent."""


def _arrow_type(value) -> pa.DataType:
    if isinstance(value, bool):
        return pa.bool_()
    if isinstance(value, int):
        return pa.int64()
    if isinstance(value, float):
        return pa.float64()
    return pa.string()


def schema(spec: Spec) -> pa.Schema:
    """The table's schema: settings, extra varied keys, results; units and descriptions in field metadata."""
    docs = dict(SETTING_DOCS)
    extra = [c for c in flight(spec, 0).columns if c not in docs]
    for col in extra:  # types from every variant / first level (the scenario's own field types)
        types = {_arrow_type(flight(spec, i).columns[col]) for i in range(min(spec.n_flights, len(spec.variants)))}
        typ = pa.float64() if types == {pa.int64(), pa.float64()} else types.pop()
        unit = next((u for s, u in _UNIT_SUFFIX.items() if col.endswith(s)), "")
        docs[col] = (typ, unit, f"varied setting [{col.split('.')[0]}] {col.split('.', 1)[1]}")
    docs.update(RESULT_DOCS)
    fields = [pa.field(n, t, metadata={"unit": u, "description": d}) for n, (t, u, d) in docs.items()]
    meta = {"noe.format": TABLE_FORMAT, "noe.spec_digest": spec.digest, "noe.name": spec.name,
            "noe.n_flights": str(spec.n_flights), "noe.varied": json.dumps(spec.varied),
            "noe.timing_columns": json.dumps(TIMING_COLUMNS), "noe.version": __version__}
    return pa.schema(fields, metadata=meta)


# --------------------------------------------------------------------------------------
# One flight (on a worker, or in the driver for --only)
# --------------------------------------------------------------------------------------
def _result_columns(result) -> dict:
    from noe.vehicle import State

    s = result.summary
    x_end = result.x[-1]
    sn, gn = np.asarray(result.route["start_ne"], float), np.asarray(result.route["goal_ne"], float)
    d = gn - sn
    along = float(np.dot(x_end[[State.N, State.E]] - sn, d / max(np.hypot(*d), 1e-9)))

    def num(v):
        return math.nan if v is None else float(v)

    end_agl = float(result.agl[-1])  # RunResult.agl: altitude − the recorded terrain height

    return {
        "ok": bool(result.status.ok), "collision": result.status.value in COLLISIONS,
        "non_finite": not (np.all(np.isfinite(result.u)) and np.all(np.isfinite(result.x))),
        "sim_time_s": s["sim_time_s"], "distance_flown_m": s["distance_flown_m"],
        "mean_ground_speed_mps": s["mean_ground_speed_mps"], "agl_error_mean_abs_m": s["agl_error_mean_abs_m"],
        "agl_error_max_abs_m": s["agl_error_max_abs_m"], "min_clearance_m": s["min_clearance_m"],
        "cross_track_error_mean_abs_m": s["cross_track_error_mean_abs_m"],
        "cross_track_error_max_abs_m": s["cross_track_error_max_abs_m"],
        "min_obstacle_clearance_m": num(s.get("min_obstacle_clearance_m")),
        "obstacle_count": int(s.get("obstacle_count", 0)), "mpc_updates": int(s["mpc_iterations"]),
        "update_ms_median": num(s["mpc_iteration_ms"]["median"]), "update_ms_p95": num(s["mpc_iteration_ms"]["p95"]),
        "update_ms_max": num(s["mpc_iteration_ms"]["max"]), "qp_ms_p95": num(s["qp_ms"]["p95"]),
        "qp_ms_max": num(s["qp_ms"]["max"]), "backups": int(s["interventions"]["backup"]),
        "backup_s": float(s["backup_s"]), "end_lat": float(result.latlon[-1, 0]),
        "end_lon": float(result.latlon[-1, 1]), "end_along_m": along, "end_n_m": float(x_end[State.N]),
        "end_e_m": float(x_end[State.E]), "end_agl_m": end_agl,
    }


def fly_scenario(scenario, timeout_s: float):
    """(RunResult or None, status, message, result columns) of one flight within ``timeout_s`` s of wall time."""
    from noe.mission import fly, prepare_flight

    deadline = time.perf_counter() + timeout_s

    def check(fraction: float) -> None:
        if time.perf_counter() > deadline:
            raise FlightTimeout(f"exceeded the per-flight timeout of {timeout_s:g} s of wall time at "
                                f"{100 * fraction:.0f} % of the route")

    try:
        prepared = prepare_flight(scenario)
        check(0.0)
        result = fly(prepared, progress=check)
    except FlightTimeout as exc:
        return None, "timeout", str(exc), {}
    except Exception as exc:  # recorded, never raised: the campaign goes on
        return None, "error", f"{type(exc).__name__}: {exc}", {}
    return result, result.status.value, result.message, _result_columns(result)


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "local"


def fly_one(scenario, index: int, case: int, columns: dict, timeout_s: float) -> dict:
    """The flat row of one flight: settings, status, message, metrics, timing, worker (never raises)."""
    t0 = time.perf_counter()
    _test_hang(index)
    _, status, message, metrics = fly_scenario(scenario, timeout_s)
    return make_row(index, case, columns, status, message, metrics, time.perf_counter() - t0, _worker_address())


def _test_hang(index: int) -> None:
    """Sleep as :data:`TEST_HANG_ENV` asks for flight ``index`` (tests only)."""
    value = os.environ.get(TEST_HANG_ENV)
    if value:
        hang_index, seconds = value.split(":")
        if int(hang_index) == index:
            time.sleep(float(seconds))


def make_row(index, case, columns, status, message, metrics, wall_s, worker) -> dict:
    """A row of the table (missing metrics: NaN / null)."""
    row = {"index": int(index), "case": int(case), **columns, "status": status, "message": message,
           "ok": status == "reached_goal", "collision": status in COLLISIONS}
    row.update(metrics)
    row.update(wall_time_s=float(wall_s), worker=worker,
               finished_at=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"))
    for name, (typ, _, _) in RESULT_DOCS.items():
        if name not in row:
            row[name] = math.nan if typ == pa.float64() else None
    return row


# --------------------------------------------------------------------------------------
# The output folder
# --------------------------------------------------------------------------------------
def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_table_atomic(table: pa.Table, path: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            pq.write_table(table, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


class CampaignFolder:
    """``<out>``: campaign.json (the spec's digest), spec.toml, parts/, flights.parquet, report.md; locked."""

    def __init__(self, out: str | os.PathLike, spec: Spec, *, force: bool = False, keep_flights: bool = False):
        self.out, self.spec = Path(out), spec
        self.parts = self.out / "parts"
        self.schema = schema(spec)
        self.code = flight_code_fingerprint()
        self.keep_flights = keep_flights
        self._check(force)

    def _check(self, force: bool) -> None:
        out = self.out
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--out {str(out)!r} is a file, not a folder: choose a folder")
        manifest = out / "campaign.json"
        if out.is_dir() and not manifest.exists() and any(out.iterdir()):
            raise ConfigError(f"--out {str(out)!r} holds files that are not a noe campaign: choose a new or empty "
                              f"folder (nothing of yours is replaced, not even with --force)")
        if manifest.exists():
            try:
                doc = json.loads(manifest.read_text())
                ok = doc.get("format") == RUN_FORMAT
            except (ValueError, OSError):
                doc, ok = {}, False
            if not ok:
                raise ConfigError(f"--out {str(out)!r} has a campaign.json that noe did not write: choose another "
                                  f"folder")
            if doc.get("spec_digest") != self.spec.digest:
                if not force:
                    raise ConfigError(f"--out {str(out)!r} holds campaign {doc.get('name')!r} of another spec "
                                      f"(digest {str(doc.get('spec_digest'))[:12]}, this spec's "
                                      f"{self.spec.digest[:12]}): resuming would mix them; choose another --out, "
                                      f"or --force to discard its flights")
            elif self.code not in doc.get("codes", []) and not self.keep_flights:
                self.stale_code = doc.get("codes") or ["(not recorded)"]
        self._force = force

    stale_code: list[str] | None = None
    """The flight-code fingerprints of the folder's flights when this code is not among them (else None)."""

    def check_code(self, todo: int) -> None:
        """Refuse to fly ``todo`` more flights into a folder flown by other flight code (module docstring,
        "Resume"), unless ``keep_flights``; a folder with nothing left to fly is only merged."""
        if self.stale_code is None or todo == 0:
            return
        n = len(self.finished())
        if n:
            raise ConfigError(
                f"--out {str(self.out)!r} holds {n} flights flown by other noe flight code (fingerprint "
                f"{', '.join(self.stale_code)}; this code's {self.code}): resuming would mix two versions of the "
                f"code in one table. Choose another --out, --keep-flights to keep them and fly the other "
                f"{todo} with this code (recorded in campaign.json), or --force to discard them")

    def __enter__(self) -> "CampaignFolder":
        self.out.mkdir(parents=True, exist_ok=True)
        self._lock = open(self.out / ".campaign.lock", "w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise ConfigError(f"another campaign is running into {str(self.out)!r}: wait for it, or choose another "
                              f"--out") from None
        manifest = self.out / "campaign.json"
        stale = self.stale_code is not None and self._force  # --force on a folder of other flight code
        if manifest.exists() and (stale or json.loads(manifest.read_text()).get("spec_digest") != self.spec.digest):
            self.stale_code = None
            for name in OUR_FILES[:-1]:  # --force (checked above): only our own files go
                p = self.out / name
                if p.is_dir():
                    shutil.rmtree(p)
                elif p.exists():
                    p.unlink()
        self.parts.mkdir(exist_ok=True)
        # Temp files of writes a kill interrupted (SIGKILL leaves them): ours, and no writer runs (we hold the lock).
        for tmp in [*self.parts.glob(".flight-*.parquet.*.tmp"), *self.out.glob(".flights.parquet.*.tmp")]:
            tmp.unlink(missing_ok=True)
        if not manifest.exists():
            doc = {"format": RUN_FORMAT, "name": self.spec.name, "spec_digest": self.spec.digest,
                   "spec_path": self.spec.path, "n_flights": self.spec.n_flights, "noe_version": __version__,
                   "codes": [self.code], "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")}
            if self.spec.path:
                shutil.copyfile(self.spec.path, self.out / "spec.toml")
            self._write_manifest(doc)
        return self

    def _write_manifest(self, doc: dict) -> None:
        manifest = self.out / "campaign.json"
        tmp = manifest.with_name(".campaign.json.tmp")
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
        os.replace(tmp, manifest)

    def record_code(self) -> None:
        """Add this code's fingerprint to campaign.json's ``codes`` (it is about to fly into the folder)."""
        doc = json.loads((self.out / "campaign.json").read_text())
        if self.code not in doc.get("codes", []):
            doc["codes"] = [*doc.get("codes", []), self.code]
            self._write_manifest(doc)

    def __exit__(self, *exc) -> None:
        self._lock.close()

    def part_path(self, index: int) -> Path:
        return self.parts / f"flight-{index:06d}.parquet"

    def finished(self) -> set[int]:
        """Indices with a part file (complete by construction: written under a temp name, then renamed)."""
        out = set()
        for p in self.parts.glob("flight-*.parquet"):
            with contextlib.suppress(ValueError):
                out.add(int(p.stem.split("-")[1]))
        return {i for i in out if 0 <= i < self.spec.n_flights}

    def write_row(self, row: dict) -> None:
        _write_table_atomic(pa.Table.from_pylist([row], schema=self.schema), self.part_path(row["index"]))

    def merge(self) -> Path:
        """flights.parquet: every part, by index (written atomically); its metadata names the flight code
        fingerprints campaign.json records (``noe.codes``)."""
        codes = json.loads((self.out / "campaign.json").read_text()).get("codes", [])
        return merge_parts(self.out, self.schema.with_metadata({**self.schema.metadata,
                                                                b"noe.codes": json.dumps(codes).encode()}))


def merge_parts(out: str | os.PathLike, table_schema: pa.Schema | None = None) -> Path:
    """Merge ``<out>/parts/*.parquet`` into ``<out>/flights.parquet`` sorted by index; its path."""
    out = Path(out)
    files = sorted((out / "parts").glob("flight-*.parquet"))
    tables = [pq.read_table(f) for f in files]
    if table_schema is None:
        if not tables:
            raise ConfigError(f"{str(out)!r} holds no finished flights to merge")
        table_schema = tables[0].schema
    table = pa.concat_tables([t.cast(table_schema) for t in tables]) if tables else table_schema.empty_table()
    table = table.sort_by("index")
    path = out / "flights.parquet"
    _write_table_atomic(table, path)
    return path


# --------------------------------------------------------------------------------------
# The Dask side
# --------------------------------------------------------------------------------------
def check_scheduler(address: str) -> str:
    """``tcp://HOST:PORT`` (or tls://, inproc://, ucx://) of a Dask scheduler, else ConfigError."""
    if not isinstance(address, str) or "://" not in address or not address.split("://", 1)[1]:
        raise ConfigError(f"--scheduler must be a Dask scheduler address like tcp://HOST:8786, got {address!r}")
    return address


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None):
    """A Client on a LocalCluster (``workers`` processes × 1 thread; None: the local cores) or on ``scheduler``."""
    from distributed import Client, LocalCluster

    if workers is not None and scheduler is not None:
        raise ConfigError("--dask-workers starts a local cluster and --scheduler connects to one: give one of them")
    if scheduler is not None:
        try:
            client = Client(check_scheduler(scheduler), timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        with client:
            yield client
        return
    n = workers or max(1, os.cpu_count() or 1)
    if n < 1:
        raise ConfigError(f"--dask-workers must be at least 1, got {n}")
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def _executing(dask_worker) -> list[str]:
    """Keys the worker is executing now (run on every worker by the watchdog)."""
    return [str(ts.key) for ts in dask_worker.state.executing]


class _Watchdog(threading.Thread):
    """Cancels a future executing longer than ``limit_s`` on its worker and restarts that worker."""

    def __init__(self, client, futures: dict, limit_s: float):
        super().__init__(daemon=True)
        self.client, self.by_key, self.limit_s = client, {str(f.key): f for f in futures}, limit_s
        self.seen: dict[str, float] = {}
        self.hung: dict[str, str] = {}  # key → message
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.wait(WATCHDOG_POLL_S):
            try:
                running = self.client.run(_executing)
            except Exception:  # a worker going away mid-poll: try again at the next poll
                continue
            now = time.monotonic()
            for addr, keys in running.items():
                for key in keys:
                    t0 = self.seen.setdefault(key, now)
                    if now - t0 > self.limit_s and key in self.by_key and key not in self.hung:
                        self.hung[key] = (f"hung: no return to the loop for {now - t0:.0f} s (hard timeout "
                                          f"{self.limit_s:g} s); worker {addr} restarted")
                        self.by_key[key].cancel()
                        with contextlib.suppress(Exception):
                            self.client.restart_workers([addr], timeout=60, raise_for_error=False)


@dataclass
class CampaignRun:
    """What a run did: the folder, flights flown now, flights found finished, and the merged table."""

    out: Path
    flown: int
    skipped: int
    table: Path


class _Progress:
    """A rich bar with ETA on a terminal; one line every few seconds otherwise."""

    def __init__(self, name: str, total: int, done: int, quiet: bool):
        from rich.console import Console

        self.name, self.total, self.done, self.failed, self.quiet = name, total, done, 0, quiet
        self.t0, self.start_done, self.last = time.monotonic(), done, 0.0
        self.console = Console(stderr=True)
        self.bar = None
        if not quiet and self.console.is_terminal:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=self.console)
            self.task = self.bar.add_task(f"campaign {name}", total=total, completed=done)
            self.bar.start()

    def advance(self, row: dict) -> None:
        self.done += 1
        self.failed += row["status"] != "reached_goal"
        if self.bar is not None:
            self.bar.update(self.task, advance=1, description=f"campaign {self.name} ({self.failed} not reached)")
        elif not self.quiet and (time.monotonic() - self.last > 5.0 or self.done == self.total):
            self.last = time.monotonic()
            rate = (self.done - self.start_done) / max(self.last - self.t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else math.inf
            print(f"campaign {self.name}: {self.done}/{self.total} flights ({self.failed} not reached this run), "
                  f"{60 * rate:.1f} flights/min, ETA {_fmt_s(eta)}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def _fmt_s(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    return str(_dt.timedelta(seconds=int(round(s))))


def run_campaign(spec: Spec, out: str | os.PathLike, *, workers: int | None = None, scheduler: str | None = None,
                 timeout_s: float = 600.0, force: bool = False, quiet: bool = False,
                 keep_flights: bool = False) -> CampaignRun:
    """Fly every unfinished flight of ``spec`` into ``out`` (see the module doc); the merged table at the end."""
    if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
        raise ConfigError(f"--timeout-s must be a positive number of seconds, got {timeout_s!r}")
    if scheduler is not None:
        check_scheduler(scheduler)
    if workers is not None and workers < 1:
        raise ConfigError(f"--dask-workers must be at least 1, got {workers}")
    with CampaignFolder(out, spec, force=force, keep_flights=keep_flights) as folder:
        done = folder.finished()
        todo = [i for i in range(spec.n_flights) if i not in done]
        folder.check_code(len(todo))
        if todo:
            folder.record_code()
        progress = _Progress(spec.name, spec.n_flights, len(done), quiet)
        try:
            if todo:
                _fly_all(spec, folder, todo, workers, scheduler, timeout_s, progress)
        finally:
            progress.close()
        table = folder.merge()
    return CampaignRun(Path(out), len(todo), len(done), table)


def report_only_merge(spec: Spec, out: str | os.PathLike) -> tuple[int, Path]:
    """Merge the finished flights of campaign folder ``out`` (of ``spec``; nothing flown): (finished, table)."""
    if not (Path(out) / "campaign.json").exists():
        raise ConfigError(f"--report-only: {str(out)!r} is not a campaign folder (no campaign.json): give the "
                          f"--out of a campaign")
    with CampaignFolder(out, spec) as folder:
        return len(folder.finished()), folder.merge()


def _fly_all(spec, folder, todo, workers, scheduler, timeout_s, progress) -> None:
    from distributed import as_completed

    flights = {i: flight(spec, i) for i in todo}
    with dask_client(workers, scheduler) as client:
        futures = {}
        for i, f in flights.items():
            fut = client.submit(fly_one, f.scenario, f.index, f.case, f.columns, timeout_s,
                                key=f"noe-flight-{spec.digest[:12]}-{i:06d}", pure=False, retries=0)
            futures[fut] = i
        watchdog = _Watchdog(client, futures, timeout_s * HARD_TIMEOUT_FACTOR + HARD_TIMEOUT_EXTRA_S)
        watchdog.start()
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                f = flights[i]
                if fut.status == "finished":
                    row = fut.result()
                elif str(fut.key) in watchdog.hung:
                    row = make_row(i, f.case, f.columns, "timeout", watchdog.hung[str(fut.key)], {},
                                   math.nan, "")
                else:  # the task itself failed (a worker died, an unpicklable result): recorded, the campaign goes on
                    exc = fut.exception() if fut.status == "error" else None
                    msg = f"{type(exc).__name__}: {exc}" if exc is not None else f"future {fut.status}"
                    row = make_row(i, f.case, f.columns, "error", msg, {}, math.nan, "")
                folder.write_row(row)
                progress.advance(row)
        finally:
            watchdog.stop.set()


def fly_only(spec: Spec, index: int, out: str | os.PathLike, *, timeout_s: float = 600.0, force: bool = False):
    """Fly flight ``index`` alone in this process (the workers' function) and save it as a run folder; its row."""
    from noe.sim.run_folder import RunFolder

    f = flight(spec, index)
    RunFolder(out, force=force)  # refuse a bad --out before flying
    t0 = time.perf_counter()
    result, status, message, metrics = fly_scenario(f.scenario, timeout_s)
    row = make_row(f.index, f.case, f.columns, status, message, metrics, time.perf_counter() - t0, "local")
    if result is not None:
        result.save(out, force=force)
    return row, result


"""Campaign runs on Dask: kill -9 and resume (0 lost, 0 duplicated, rows equal to a clean run), a flight
rerun alone equal bit for bit, error and timeout rows, the folder rules."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from noe.campaign.run import TIMING_COLUMNS, CampaignFolder, fly_only, run_campaign
from noe.campaign.spec import load_spec
from noe.errors import ConfigError

SPEC = """
[campaign]
name = "resume"
[base.terrain]
margin_m = 250.0
[[vary.leg]]
name = "ridge"
start = { lat = 36.2894, lon = -84.2291 }
goal = { lat = 36.2909, lon = -84.2276 }
[[vary.leg]]
name = "valley"
start = { lat = 36.3000, lon = -84.2200 }
goal = { lat = 36.3020, lon = -84.2200 }
[vary.route]
speed_kts = [25.0, 40.0]
agl_m = [6.0, 9.0]
"""  # 2 legs of 210-220 m x 2 speeds x 2 heights = 8 flights of 10-17 s simulated


def _spec(tmp_path, text=SPEC):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


def _rows(table_path):
    return {r["index"]: r for r in pq.read_table(table_path).to_pylist()}


def _same(a: dict, b: dict) -> bool:
    """Rows equal in every column but timing and worker (NaN equal to NaN)."""
    for k in a:
        if k in TIMING_COLUMNS:
            continue
        x, y = a[k], b[k]
        if not (x == y or (isinstance(x, float) and isinstance(y, float) and x != x and y != y)):
            return False
    return True


@pytest.mark.slow
def test_kill_and_resume_loses_and_duplicates_nothing(tmp_path):
    spec_path = _spec(tmp_path)
    spec = load_spec(spec_path)
    n = spec.n_flights
    clean = run_campaign(spec, tmp_path / "clean", workers=2, timeout_s=120, quiet=True)
    reference = _rows(clean.table)
    assert sorted(reference) == list(range(n))
    assert all(r["status"] == "reached_goal" for r in reference.values())

    out = tmp_path / "killed"
    cmd = [str(Path(sys.executable).parent / "noe"), "campaign", str(spec_path), "--out", str(out),
           "--dask-workers", "2", "--timeout-s", "120"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    parts = out / "parts"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(parts.glob("flight-*.parquet"))) < 2:
        assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its Dask workers, mid-run
    proc.wait()
    killed_at = sorted(int(p.stem.split("-")[1]) for p in parts.glob("flight-*.parquet"))
    assert 2 <= len(killed_at) < n, killed_at  # killed mid-run, with flights finished and flights to go
    print(f"SIGKILL with {len(killed_at)} of {n} flights finished: {killed_at}")
    assert not (out / "flights.parquet").exists()

    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert f"flown {n - len(killed_at)}, already finished {len(killed_at)}" in result.stdout
    table = pq.read_table(out / "flights.parquet")
    indices = table.column("index").to_pylist()
    assert indices == list(range(n))  # each index exactly once, in order
    rows = _rows(out / "flights.parquet")
    assert all(_same(rows[i], reference[i]) for i in range(n))
    assert not list(parts.glob(".*"))  # no temp file left behind by the kill

    # flight 5 alone, in this process: the same row bit for bit
    row, result = fly_only(spec, 5, tmp_path / "only5")
    assert _same(row, reference[5])
    assert (tmp_path / "only5" / "summary.json").exists()


def test_error_and_timeout_rows_and_the_campaign_goes_on(tmp_path):
    spec = load_spec(_spec(tmp_path, """
[campaign]
name = "bad"
[[vary.leg]]
name = "long"
start = { lat = 36.2894, lon = -84.2291 }
goal = { lat = 36.3128, lon = -84.2124 }
[[vary.leg]]
name = "edge"
start = { lat = 36.2894, lon = -84.2291 }
goal = { lat = 40.0, lon = -84.2291 }
"""))
    run = run_campaign(spec, tmp_path / "out", workers=1, timeout_s=0.3, quiet=True)
    rows = _rows(run.table)
    assert sorted(rows) == [0, 1]
    assert rows[0]["status"] == "timeout" and "per-flight timeout of 0.3 s" in rows[0]["message"]
    assert rows[1]["status"] == "error" and rows[1]["message"].startswith("ConfigError: the goal point")
    assert rows[0]["ok"] is False and rows[1]["collision"] is False
    assert rows[1]["agl_error_max_abs_m"] != rows[1]["agl_error_max_abs_m"]  # NaN: nothing was flown
    assert rows[0]["worker"].startswith("tcp://")


def test_folder_rules(tmp_path):
    spec = load_spec(_spec(tmp_path))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not a noe campaign"):
        CampaignFolder(mine, spec, force=True)
    assert (mine / "notes.txt").read_text() == "mine" and len(list(mine.iterdir())) == 1
    out = tmp_path / "camp"
    with CampaignFolder(out, spec) as folder:
        assert folder.finished() == set()
        with pytest.raises(ConfigError, match="another campaign is running"):
            CampaignFolder(out, spec).__enter__()
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["spec_digest"] == spec.digest and manifest["n_flights"] == 8
    other = load_spec(_spec(tmp_path, SPEC.replace("40.0", "41.0")))
    with pytest.raises(ConfigError, match="of another spec"):
        CampaignFolder(out, other)
    (out / "parts" / "flight-000001.parquet").write_bytes(b"x")
    (out / "keep.txt").write_text("x")
    with CampaignFolder(out, other, force=True) as folder:  # --force: noe's files go, the user's stay
        assert folder.finished() == set()
    assert (out / "keep.txt").exists()
    assert json.loads((out / "campaign.json").read_text())["spec_digest"] == other.digest


def test_timing_columns_are_real_columns(tmp_path):
    from noe.campaign.run import schema

    assert set(TIMING_COLUMNS) <= set(schema(load_spec(_spec(tmp_path))).names)


@pytest.mark.slow
def test_a_hung_flight_is_cancelled_its_worker_restarted_and_the_campaign_completes(tmp_path, monkeypatch):
    """Flight 0 sleeps on its worker before flying (TEST_HANG_ENV): it never returns to its loop, so the
    per-update timeout cannot see it; the watchdog cancels it after 1.5 × timeout + 10 s, restarts its
    worker, and the row is `timeout`; the other flights fly (one on the restarted worker)."""
    from noe.campaign.run import HARD_TIMEOUT_EXTRA_S, HARD_TIMEOUT_FACTOR, TEST_HANG_ENV, fly_scenario
    from noe.campaign.spec import flight

    spec = load_spec(_spec(tmp_path, SPEC.replace("agl_m = [6.0, 9.0]", "agl_m = [6.0]")))  # 4 flights
    fly_scenario(flight(spec, 1).scenario, 120.0)  # numba's cache written here, so a worker only loads it
    timeout_s = 10.0
    hard = timeout_s * HARD_TIMEOUT_FACTOR + HARD_TIMEOUT_EXTRA_S
    monkeypatch.setenv(TEST_HANG_ENV, "0:3600")  # the workers inherit it
    t0 = time.monotonic()
    run = run_campaign(spec, tmp_path / "out", workers=2, timeout_s=timeout_s, quiet=True)
    elapsed = time.monotonic() - t0
    rows = _rows(run.table)
    assert sorted(rows) == [0, 1, 2, 3]
    assert rows[0]["status"] == "timeout" and rows[0]["message"].startswith("hung: no return to the loop"), rows[0]
    assert f"hard timeout {hard:g} s" in rows[0]["message"] and "restarted" in rows[0]["message"]
    assert all(rows[i]["status"] == "reached_goal" for i in (1, 2, 3)), [rows[i]["message"] for i in (1, 2, 3)]
    print(f"campaign done in {elapsed:.1f} s (hard timeout {hard:g} s); row 0: {rows[0]['message']}")
    assert hard < elapsed < hard + 60.0  # found within a few polls, not after the hour's sleep


def test_temp_files_of_a_killed_write_are_removed_on_resume(tmp_path):
    spec = load_spec(_spec(tmp_path))
    out = tmp_path / "camp"
    with CampaignFolder(out, spec):
        pass
    stale = out / "parts" / ".flight-000003.parquet.abc123.tmp"  # what SIGKILL mid-write leaves
    stale.write_bytes(b"half a file")
    with CampaignFolder(out, spec) as folder:
        assert not stale.exists() and folder.finished() == set()


def test_a_folder_flown_by_other_flight_code_is_not_resumed_without_a_flag(tmp_path):
    """campaign.json records the flight code's fingerprint; a restart of other code with finished flights and
    flights left is refused before anything is written (--keep-flights keeps them and records both codes,
    --force discards them); a folder with nothing left to fly is only merged; the table names its codes."""
    from noe.studies.common import flight_code_fingerprint

    spec = load_spec(_spec(tmp_path))
    out = tmp_path / "camp"
    row, _ = fly_only(spec, 1, tmp_path / "one", timeout_s=600.0)
    with CampaignFolder(out, spec) as folder:
        folder.write_row(row)
    manifest = out / "campaign.json"
    doc = json.loads(manifest.read_text())
    assert doc["codes"] == [flight_code_fingerprint()]
    doc["codes"] = ["0123456789ab"]  # as if an older version of the code had flown flight 1
    manifest.write_text(json.dumps(doc))
    before = sorted(p.name for p in out.rglob("*")), manifest.read_text()
    with pytest.raises(ConfigError, match="other noe flight code .*0123456789ab.*--keep-flights"):
        run_campaign(spec, out, workers=1, quiet=True)
    assert (sorted(p.name for p in out.rglob("*")), manifest.read_text()) == before  # nothing written
    with CampaignFolder(out, spec, keep_flights=True) as folder:
        folder.check_code(7)  # kept: no refusal
        folder.record_code()
        assert folder.finished() == {1}
        table = folder.merge()
    assert json.loads(manifest.read_text())["codes"] == ["0123456789ab", flight_code_fingerprint()]
    meta = pq.read_schema(table).metadata
    assert json.loads(meta[b"noe.codes"]) == ["0123456789ab", flight_code_fingerprint()]
    assert _same(_rows(table)[1], row)
    doc["codes"] = ["0123456789ab"]
    manifest.write_text(json.dumps(doc))
    with CampaignFolder(out, spec) as folder:
        folder.check_code(0)  # nothing left to fly: no mixing, no refusal
    with CampaignFolder(out, spec, force=True) as folder:  # --force: the old code's flights go
        assert folder.finished() == set()
    assert json.loads(manifest.read_text())["codes"] == [flight_code_fingerprint()]

"""``noe terrain info`` / ``profile``: JSON checked against independent readings, errors as one line + exit 2."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyproj
import pytest
import rasterio
import rasterio.warp
from affine import Affine
from click.testing import CliRunner
from terrain_files import write_dted, write_geotiff

from noe.cli import cli
from noe.cli.terrain import _atomic
from noe.terrain import demo_dem_path

GEOD = pyproj.Geod(ellps="WGS84")


def run(*args):
    return CliRunner().invoke(cli, ["terrain", *map(str, args)])


def info_json(*paths, extra=()):
    result = run("info", "--json", *extra, *paths)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)  # exactly one JSON object on stdout


def assert_one_line_error(result, *fragments):
    assert result.exit_code == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0]


# -- info --json -----------------------------------------------------------------------------------
def test_info_json_dted0_tile(adams_tile):
    s = info_json(adams_tile)
    with rasterio.open(adams_tile) as ds:
        band = ds.read(1)
    assert s["crs"] == "EPSG:4326"
    assert s["bounds_lonlat"] == pytest.approx([-122.0, 46.0, -121.0, 47.0], abs=1e-9)
    assert s["shape"] == [121, 121]
    n = GEOD.inv(-121.5, 46.5 - 1 / 240, -121.5, 46.5 + 1 / 240)[2]
    e = GEOD.inv(-121.5 - 1 / 240, 46.5, -121.5 + 1 / 240, 46.5)[2]
    assert s["post_spacing_m"] == pytest.approx([n, e], abs=1e-3)
    assert (s["min_m"], s["max_m"]) == (band.min(), band.max()) == (254, 4256)
    assert s["voids"] == 0


def test_info_json_mosaic_of_two_tiles(dted0):
    s = info_json(dted0("w122/n46"), dted0("w122/n45"))
    assert s["shape"] == [241, 121]
    assert s["bounds_lonlat"] == pytest.approx([-122.0, 45.0, -121.0, 47.0], abs=1e-9)
    assert s["min_m"] == 7 and s["max_m"] == 4256


def test_info_json_dted1_voids_never_show_as_minus_32767(saotome):
    with rasterio.open(saotome) as ds:
        band = ds.read(1)
    real = band[band != -32767]
    s = info_json(saotome)
    assert s["voids"] == 4072 == int((band == -32767).sum())
    assert s["min_m"] == real.min() < 0 and s["max_m"] == 1979
    assert s["bounds_lonlat"] == pytest.approx([6.0, 0.0, 7.0, 1.0], abs=1e-9)
    assert s["post_spacing_m"][0] == pytest.approx(92.1, abs=0.1)


def test_info_json_dted0_above_50n_with_negative_heights(tmp_path):
    """A tile never seen before: 55° N (DTED0 has 61 columns there) below sea level everywhere."""
    rows, cols = 121, 61
    heights = -400 + (np.add.outer(np.arange(rows), np.arange(cols)) % 390)
    path = write_dted(tmp_path / "n55.dt0", heights, 55, 10)
    s = info_json(path)
    assert s["shape"] == [121, 61]
    assert s["bounds_lonlat"] == pytest.approx([10.0, 55.0, 11.0, 56.0], abs=1e-9)
    assert (s["min_m"], s["max_m"]) == (heights.min(), heights.max()) == (-400, -220)
    e = GEOD.inv(10.5 - 1 / 120, 55.5, 10.5 + 1 / 120, 55.5)[2]
    assert s["post_spacing_m"][1] == pytest.approx(e, abs=1e-3)


def test_info_json_utm_geotiff(tmp_path):
    t = Affine(30.0, 0, 600000.0, 0, -30.0, 5120000.0)
    path = write_geotiff(tmp_path / "utm.tif", np.linspace(100, 900, 40 * 50).reshape(40, 50), "EPSG:32610", t)
    s = info_json(path)
    assert s["crs"] == "EPSG:32610" and s["geographic"] is False
    assert s["shape"] == [40, 50]
    assert s["post_spacing_m"] == [30.0, 30.0]
    centres = (600015.0, 5120000.0 - 15.0 - 39 * 30, 600015.0 + 49 * 30, 5119985.0)
    expected = rasterio.warp.transform_bounds("EPSG:32610", "EPSG:4326", *centres, densify_pts=21)
    assert s["bounds_lonlat"] == pytest.approx(list(expected), abs=1e-8)
    assert -122.0 < s["bounds_lonlat"][0] < -121.0 and 46.0 < s["bounds_lonlat"][1] < 46.3
    assert (s["min_m"], s["max_m"]) == (100.0, 900.0)


def test_info_json_demo_npz():
    s = info_json(demo_dem_path())
    assert s["shape"] == [344, 403]
    assert s["bounds_lonlat"][3] == pytest.approx(36.44625 - 1 / 2400, abs=1e-9)  # north = post row 0
    assert (s["min_m"], s["max_m"]) == (236, 1076)


def test_info_text(adams_tile):
    result = run("info", adams_tile)
    assert result.exit_code == 0
    assert "EPSG:4326" in result.stdout and "121 rows × 121 cols" in result.stdout
    assert "lon -122.000000 … -121.000000°, lat 46.000000 … 47.000000° (post centres)" in result.stdout


# -- errors: one line, exit 2 ---------------------------------------------------------------------
def test_error_missing_file(tmp_path):
    assert_one_line_error(run("info", tmp_path / "none.dt0"), "not found", "none.dt0")


def test_error_not_a_dem(tmp_path):
    path = tmp_path / "readme.dt0"
    path.write_text("hello")
    assert_one_line_error(run("info", path), "readme.dt0", "not an elevation raster")


def test_error_truncated_dted(tmp_path, adams_tile):
    path = tmp_path / "n46.dt0"
    path.write_bytes(adams_tile.read_bytes()[:15_000])
    assert_one_line_error(run("info", "--json", path), "n46.dt0", "truncated or corrupt")


def test_error_all_void(tmp_path):
    path = write_dted(tmp_path / "n10.dt0", np.full((121, 121), -32767), 10, 10)
    assert_one_line_error(run("info", path), "n10.dt0", "all 14641 posts are voids")


def test_error_tiles_that_do_not_touch(dted0):
    assert_one_line_error(run("info", dted0("w123/n45"), dted0("w121/n45")), "do not touch", "w123/n45.dt0",
                          "w121/n45.dt0")


def test_error_voids_refused(saotome):
    assert_one_line_error(run("info", "--voids", "refuse", saotome), "4072 void posts")


# -- profile ---------------------------------------------------------------------------------------
def test_profile_over_mt_adams_writes_png_and_csv(tmp_path, dted0):
    png, table = tmp_path / "p.png", tmp_path / "p.csv"
    result = run("profile", dted0("w122/n46"), dted0("w122/n45"), "--from", "46.25,-121.4909",
                 "--to", "45.95,-121.4909", "--ds", 50, "--out", png, "--csv", table)
    assert result.exit_code == 0, result.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(table) as fh:
        rows = list(csv.DictReader(fh))
    s = np.array([float(r["s_m"]) for r in rows])
    fpa = np.array([float(r["fpa_deg"]) for r in rows])
    length = GEOD.inv(-121.4909, 46.25, -121.4909, 45.95)[2]
    assert s[-1] == pytest.approx(length, abs=1e-3) and np.allclose(np.diff(s)[:-1], 50.0)
    assert f"length {length / 1000:.3f} km" in result.stdout
    assert f"max |terrain flight-path angle| {np.abs(fpa).max():.2f}°" in result.stdout
    assert 20 < np.abs(fpa).max() < 60  # Mt. Adams' flanks
    assert max(float(r["elevation_m"]) for r in rows) > 3400
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.csv", "p.png"]  # no temporary files left


def test_profile_off_the_dem_writes_nothing(tmp_path, adams_tile):
    png = tmp_path / "p.png"
    result = run("profile", adams_tile, "--from", "46.2,-121.5", "--to", "45.5,-121.5", "--out", png)
    assert_one_line_error(result, "--to point (45.50000, -121.50000) is not on", "n46.dt0")
    assert list(tmp_path.iterdir()) == []


def test_profile_bad_coordinates(adams_tile):
    assert_one_line_error(run("profile", adams_tile, "--from", "46.2", "--to", "46.3,-121.5"), "--from must be LAT,LON")


def test_atomic_write_leaves_nothing_on_error(tmp_path):
    target = tmp_path / "out.png"
    with pytest.raises(RuntimeError):
        with _atomic(str(target), "--out") as tmp:
            Path(tmp).write_bytes(b"half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_real_command_exit_status_and_no_traceback(tmp_path):
    noe = Path(sys.executable).parent / "noe"
    if not noe.exists():
        pytest.skip("the noe console script is not installed in this environment")
    proc = subprocess.run([str(noe), "terrain", "info", str(tmp_path / "missing.dt2")], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stdout == "" and proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr


@pytest.mark.parametrize("suffix, magic", [(".jpg", b"\xff\xd8\xff"), (".pdf", b"%PDF"), (".svg", b"<?xml"),
                                           (".PNG", b"\x89PNG")])
def test_profile_figure_format_follows_the_suffix(tmp_path, adams_tile, suffix, magic):
    out = tmp_path / f"p{suffix}"
    result = run("profile", adams_tile, "--from", "46.20,-121.49", "--to", "46.18,-121.49", "--out", out)
    assert result.exit_code == 0, result.output
    assert out.read_bytes().startswith(magic)


@pytest.mark.parametrize("name", ["p.xyz", "p"])
def test_profile_refuses_a_figure_suffix_it_cannot_write(tmp_path, adams_tile, name):
    result = run("profile", adams_tile, "--from", "46.20,-121.49", "--to", "46.18,-121.49", "--out", tmp_path / name)
    assert_one_line_error(result, "--out", ".png")
    assert list(tmp_path.iterdir()) == []


def test_terrain_help_lists_whole_descriptions():
    listing = run("--help").output.split("Commands:")[1]
    assert "..." not in listing, listing

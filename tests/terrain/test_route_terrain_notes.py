"""What a flight says before it flies: approximations of the terrain, shortfalls of a random field, the time."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from affine import Affine
from terrain_files import data_dir, write_geotiff

from noe.control.basis import BasisSpec
from noe.mission import estimate, prepare_flight
from noe.scenario import scenario_from_dict

SAO_TOME = data_dir() / "dted1_saotome" / "n00_e006_3arc_v2.dt1"


def _utm_hills(path, post_m=10.0, size=400):
    """A 4 km × 4 km UTM zone 10N GeoTIFF of smooth hills at ``post_m`` posts (near 46.2° N, 121.5° W)."""
    x0, y0 = 580_000.0, 5_120_000.0
    i, j = np.mgrid[0:size, 0:size]
    z = 800.0 + 40.0 * np.sin(i / 37.0) * np.cos(j / 53.0)
    return write_geotiff(path, z, "EPSG:32610", Affine(post_m, 0.0, x0, 0.0, -post_m, y0 + size * post_m))


def _scenario(dem, start, goal, **terrain):
    return scenario_from_dict({"terrain": {"dem": [str(dem)], **terrain},
                               "route": {"start": list(start), "goal": list(goal)}})


def _inside_utm(frac_n, frac_e):
    from pyproj import Transformer

    x0, y0 = 580_000.0, 5_120_000.0
    lon, lat = Transformer.from_crs("EPSG:32610", "EPSG:4326", always_xy=True).transform(
        x0 + 4000.0 * frac_e, y0 + 4000.0 * frac_n)
    return lat, lon


def test_a_route_inside_a_utm_geotiff_is_accepted_and_its_resampling_said(tmp_path):
    """The margin is cut at the raster's projected extent (not at the larger lon/lat box around it),
    and 10 m posts resampled to the 25 m grid are reported."""
    dem = _utm_hills(tmp_path / "hills.tif")
    prepared = prepare_flight(_scenario(dem, _inside_utm(0.2, 0.2), _inside_utm(0.8, 0.75)))
    assert any("10.0 m posts are resampled to the 25 m local grid" in n for n in prepared.notes), prepared.notes
    same = prepare_flight(_scenario(dem, _inside_utm(0.2, 0.2), _inside_utm(0.8, 0.75), spacing_m=10.0))
    assert not any("resampled" in n for n in same.notes)


@pytest.mark.skipif(not SAO_TOME.exists(), reason=f"needs the São Tomé DTED1 tile in {SAO_TOME.parent} "
                                                  f"(../shared/data; set NOE_DATA_DIR)")
def test_a_route_over_filled_voids_says_how_much_was_filled():
    from noe.terrain import read_dem

    dem = read_dem([str(SAO_TOME)])
    rows, cols = np.nonzero(dem.void_mask)
    # a route across the densest void cluster: its centre, ± 1.5 km east-west
    r, c = int(np.median(rows)), int(np.median(cols))
    lat = float(dem.post_y()[r])
    lon = float(dem.post_x()[c])
    prepared = prepare_flight(_scenario(SAO_TOME, (lat, lon - 0.0135), (lat, lon + 0.0135)))
    note = next(n for n in prepared.notes if "were voids, filled" in n)
    voids, posts = prepared.terrain.voids_in_region, prepared.terrain.posts_in_region
    assert voids > 0 and f"{voids} of the {posts} DEM posts" in note


def test_the_estimate_is_distance_over_speed_and_says_when_a_run_is_long():
    mpc = SimpleNamespace(dt=0.05, update_steps=10, n_steps=201, basis=BasisSpec("laguerre", 5, 0.97))
    short = SimpleNamespace(route=SimpleNamespace(length_m=1000.0, speed_mps=10.0), mpc=mpc, time_limit_s=360.0)
    assert estimate(short).startswith("expect ≈ 100 s of flight (200 MPC updates; time limit 360 s)")
    assert "long run" not in estimate(short)
    long = SimpleNamespace(route=SimpleNamespace(length_m=40_000.0, speed_mps=5.0), mpc=mpc, time_limit_s=24060.0)
    assert estimate(long).startswith("expect ≈ 8000 s of flight (16000 MPC updates")
    assert "a long run" in estimate(long)


def test_a_random_field_that_cannot_be_placed_whole_says_so():
    doc = {"route": {"start": [36.2894, -84.2291], "goal": [36.2972, -84.2235]},
           "obstacles": {"random_count": 400, "random_seed": 2, "corridor_m": 20.0}}
    prepared = prepare_flight(scenario_from_dict(doc))
    placed = prepared.settings["obstacles"]["count"]
    assert placed < 400
    assert any(f"placed {placed} of the 400 obstacles asked for" in n for n in prepared.notes), prepared.notes

"""Obstacle geometry and import: clearances, sag, wall crossings, GeoJSON (OSM-style) and TOML."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from noe.errors import ConfigError
from noe.obstacles import Cylinder, ObstacleSet, Wire, load_geojson, obstacles_from_geojson, place, random_obstacles
from noe.obstacles.io import FEET, load_obstacle_toml, parse_length

from .conftest import DATA, ORIGIN


def test_cylinder_clearance_is_horizontal_below_the_top_and_3d_above(terrain):
    (c,) = place([Cylinder(0.0, 0.0, 3.0, 20.0)], terrain)
    assert c.top_m == 120.0
    assert c.clearance(10.0, 0.0, 110.0) == pytest.approx(7.0)
    assert c.clearance(1.0, 0.0, 110.0) == pytest.approx(-2.0)  # inside
    assert c.clearance(7.0, 0.0, 123.0) == pytest.approx(5.0)  # 3-4-5 above the rim


def test_wire_sag_is_at_mid_span_and_its_wall_blocks_flight_under_it(terrain):
    (w,) = place([Wire(((0.0, -100.0), (0.0, 100.0)), (20.0, 20.0), sag_m=2.0)], terrain)
    d, h = w.plan_nearest(np.array([5.0]), np.array([0.0]))
    assert d[0] == pytest.approx(5.0) and h[0] == pytest.approx(118.0)  # 100 + 20 − 2 at mid-span
    d, h = w.plan_nearest(np.array([0.0]), np.array([-100.0]))
    assert h[0] == pytest.approx(120.0)  # no sag at a support
    assert w.clearance(0.0, 0.0, 125.0) == pytest.approx(7.0, abs=1e-3)  # chords of the sag parabola
    assert w.crossing_depth(np.array([-5.0, 0.0, 110.0]), np.array([5.0, 0.0, 110.0])) == pytest.approx(8.0)
    assert w.crossing_depth(np.array([-5.0, 0.0, 125.0]), np.array([5.0, 0.0, 125.0])) < 0.0  # over it
    world = ObstacleSet([w])
    c, i = world.clearance_chord([-5.0, 0.0, 110.0], [5.0, 0.0, 110.0])
    assert i == 0 and c == pytest.approx(-8.0)


@pytest.mark.parametrize("make, fragment", [
    (lambda: Wire(((0.0, 0.0),), (10.0,)), "at least 2 support"),
    (lambda: Wire(((0.0, 0.0), (0.0, 10.0)), (10.0, -1.0)), "height_m"),
    (lambda: Cylinder(0.0, 0.0, -1.0, 10.0), "radius_m"),
    (lambda: Cylinder(0.0, 0.0, 1.0, -10.0), "height_m"),
    (lambda: Wire(((0.0, 0.0), (0.0, 10.0)), (10.0, 10.0), sag_m=12.0), "sag_m"),
])
def test_bad_geometry_is_refused(make, fragment):
    with pytest.raises(ConfigError, match=fragment):
        make()


@pytest.mark.parametrize("text, metres", [(25, 25.0), ("25", 25.0), ("25 m", 25.0), ("25m", 25.0),
                                          ("82 ft", 82 * FEET), ("25;30", 25.0), ("12,5", 12.5), (None, None)])
def test_lengths_as_osm_writes_them(text, metres):
    assert parse_length(text, "height") == (pytest.approx(metres) if metres is not None else None)


def test_bad_length_is_named():
    with pytest.raises(ConfigError, match="length like"):
        parse_length("tall", "feature 3 height")


def test_osm_export_with_mixed_geometries(frame, terrain):
    obs, report = load_geojson(DATA / "osm_mixed.geojson", frame, terrain)
    wires = [o for o in obs if isinstance(o, Wire)]
    cyl = [o for o in obs if isinstance(o, Cylinder)]
    assert report.wires == len(wires) == 3  # one LineString + a MultiLineString of two parts
    assert report.cylinders == len(cyl) == 4
    assert dict(report.skipped) == {"Polygon": 2, "MultiPolygon": 1, "no geometry": 1}
    line = next(w for w in wires if w.kind == "line")
    assert line.heights_m == (25.0, 25.0, 25.0) and len(line.points_ne) == 3
    assert all(w.heights_m[0] == 10.0 for w in wires if w.kind == "minor_line")  # default for power=minor_line
    tower = next(c for c in cyl if c.kind == "tower")
    assert (tower.height_m, tower.radius_m) == (30.0, 3.0)  # defaults for power=tower
    pole = next(c for c in cyl if c.kind == "pole")
    assert pole.height_m == pytest.approx(82 * FEET) and pole.radius_m == 0.5
    tree = next(c for c in cyl if c.kind == "tree")
    assert (tree.height_m, tree.radius_m) == (18.0, 2.5)
    # positions: the line's first point is the tower's; lon/lat → local north/east
    assert tower.n == pytest.approx(0.0, abs=0.5) and tower.e == pytest.approx(-386.4, abs=2.0)
    assert line.points_ne[0] == pytest.approx((tower.n, tower.e))
    assert "2 Polygon" in report.describe() and "1 MultiPolygon" in report.describe()


def test_swapped_coordinates_are_detected(frame, terrain):
    doc = {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [ORIGIN[0], ORIGIN[1]]}}
    with pytest.raises(ConfigError, match=r"looks like \[lat, lon\].*\[lon, lat\]"):
        obstacles_from_geojson(doc, frame, terrain)


def test_features_outside_the_terrain_error_drop_or_clip(frame, terrain):
    far = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "far mast"},
         "geometry": {"type": "Point", "coordinates": [-121.49, 46.17]}},
        {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [-121.49, 46.15]}},
    ]}
    with pytest.raises(ConfigError, match="far mast.*outside the terrain.*widen"):
        obstacles_from_geojson(far, frame, terrain, outside="error")
    for policy in ("drop", "clip"):  # a cylinder beyond the terrain is dropped and counted either way
        obs, report = obstacles_from_geojson(far, frame, terrain, outside=policy)
        assert len(obs) == 1 and report.dropped_outside == 1 and "1 dropped beyond it" in report.describe()


def test_a_feature_on_another_continent_is_not_a_margin_problem(frame, terrain):
    sydney = {"type": "Feature", "properties": {"name": "opera mast"},
              "geometry": {"type": "Point", "coordinates": [151.21, -33.86]}}
    with pytest.raises(ConfigError, match="km from it: it is not near this route, so widening margin_m cannot help"):
        obstacles_from_geojson(sydney, frame, terrain, outside="error")


def _line_across(frame, lats_lons):
    return {"type": "Feature", "properties": {"power": "line", "height": "20", "sag_m": 2.0, "name": "L"},
            "geometry": {"type": "LineString", "coordinates": [[lon, lat] for lat, lon in lats_lons]}}


def test_a_line_beyond_the_terrain_is_clipped_with_heights_and_sag_kept(frame, terrain):
    """Closed form: a straight north-south line through the origin of a flat ±1500 m terrain, from 5 km
    south to 5 km north, is cut at n = ±(1500 − inset); heights 20 m and sag 2 m are kept."""
    lat_s, _ = frame.to_geodetic(-5000.0, 0.0)
    lat_n, _ = frame.to_geodetic(5000.0, 0.0)
    doc = _line_across(frame, [(float(lat_s), -121.49), (float(lat_n), -121.49)])
    with pytest.raises(ConfigError, match="outside the terrain"):
        obstacles_from_geojson(doc, frame, terrain, outside="error")
    dropped, report = obstacles_from_geojson(doc, frame, terrain, outside="drop")
    assert dropped == [] and report.dropped_outside == 1
    (wire,), report = obstacles_from_geojson(doc, frame, terrain)  # clip is the default
    assert report.clipped == 1 and report.wires == 1 and report.dropped_outside == 0
    assert "1 clipped to the terrain" in report.describe()
    pts = wire.points
    assert pts[0, 0] == pytest.approx(-1499.0, abs=1e-6) and pts[-1, 0] == pytest.approx(1499.0, abs=1e-6)
    assert np.allclose(pts[:, 1], 0.0, atol=0.05)  # aeqd meridian through the origin: e = 0
    assert wire.heights_m == pytest.approx((20.0, 20.0)) and wire.sag_m == 2.0


def test_a_line_leaving_and_reentering_becomes_two_wires_with_interpolated_heights(frame, terrain):
    """A V-shaped line whose apex is beyond the east edge: two pieces; the cut support's height is the
    linear interpolation of the span's support heights (closed form from the cut position)."""
    def ll(n, e):
        lat, lon = frame.to_geodetic(n, e)
        return float(lat), float(lon)
    doc = {"type": "Feature", "properties": {"power": "line", "name": "V"},
           "geometry": {"type": "LineString", "coordinates": [[ll(-1000, 0)[1], ll(-1000, 0)[0]],
                                                              [ll(0, 3000)[1], ll(0, 3000)[0]],
                                                              [ll(1000, 0)[1], ll(1000, 0)[0]]]}}
    obs, report = obstacles_from_geojson(doc, frame, terrain)
    assert report.clipped == 1 and len(obs) == 2 and all(isinstance(w, Wire) for w in obs)
    for w in obs:
        assert np.max(w.points[:, 1]) == pytest.approx(1499.0, abs=1e-6)
        assert w.heights_m == pytest.approx((25.0, 25.0))  # power=line default on both supports
    # a line whose supports carry different heights: the cut end gets the interpolated height
    from noe.obstacles.io import clip_wire_parts
    (pts, hs), = clip_wire_parts([(0.0, 0.0), (0.0, 3000.0)], [10.0, 40.0], terrain)
    assert pts[-1][1] == pytest.approx(1499.0) and hs[-1] == pytest.approx(10.0 + 30.0 * 1499.0 / 3000.0)


def test_a_one_point_wire_in_geojson_is_refused(frame, terrain):
    doc = {"type": "Feature", "properties": {"power": "line"},
           "geometry": {"type": "LineString", "coordinates": [[-121.49, 46.15]]}}
    with pytest.raises(ConfigError, match="at least 2 points"):
        obstacles_from_geojson(doc, frame, terrain)


def test_toml_obstacle_file(tmp_path, frame, terrain):
    p = tmp_path / "obs.toml"
    p.write_text('[[cylinder]]\nlat = 46.151\nlon = -121.49\nradius_m = 2.0\nheight_m = 12.0\n'
                 '[[wire]]\npoints = [[46.152, -121.491], [46.152, -121.489]]\nheight_m = 15.0\nsag_m = 1.0\n')
    cyl, wire = load_obstacle_toml(p, frame, terrain)
    assert cyl.n == pytest.approx(111.2, abs=0.5) and cyl.radius_m == 2.0
    assert wire.heights_m == (15.0, 15.0) and wire.sag_m == 1.0
    p.write_text('[[cylinder]]\nlat = 46.151\nlon = -121.49\nradius = 2.0\n')
    with pytest.raises(ConfigError, match="unknown key"):
        load_obstacle_toml(p, frame, terrain)


def test_random_field_is_seeded_and_stays_in_the_corridor(terrain):
    a = random_obstacles(terrain, (0.0, 0.0), (1000.0, 0.0), 10, np.random.default_rng(7), corridor_m=150.0)
    b = random_obstacles(terrain, (0.0, 0.0), (1000.0, 0.0), 10, np.random.default_rng(7), corridor_m=150.0)
    assert a == b and len(a) == 10
    assert any(isinstance(o, Wire) for o in a) and any(isinstance(o, Cylinder) for o in a)
    for o in a:
        if isinstance(o, Cylinder):
            assert abs(o.e) <= 75.0 and 100.0 <= o.n <= 900.0
        else:  # a wire crosses the whole corridor
            (n0, e0), (n1, e1) = o.points_ne
            assert e0 * e1 < 0 and min(abs(e0), abs(e1)) > 75.0
    trees = [o for o in a if isinstance(o, Cylinder)]
    for i, s in enumerate(trees):
        for t in trees[i + 1:]:
            assert math.hypot(s.n - t.n, s.e - t.e) > s.radius_m + t.radius_m + 10.0


def test_geojson_must_be_geojson(tmp_path, frame, terrain):
    p = tmp_path / "x.geojson"
    p.write_text("{not json")
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_geojson(p, frame, terrain)
    p.write_text(json.dumps({"features": []}))
    with pytest.raises(ConfigError, match="not a GeoJSON"):
        load_geojson(p, frame, terrain)

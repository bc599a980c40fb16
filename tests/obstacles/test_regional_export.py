"""A regional power-line export (far larger than the route's terrain) flown with the default settings.

The export is built here in the shape overpass-turbo writes for
``[power=line]`` over a region (FeatureCollection, ``way/…`` ids, OSM tags,
no height tags, a 245-vertex high-voltage line running 70 km across the
region and its towers as nodes).  Before clipping existed, the default
refused the whole file and ``outside="drop"`` dropped the line, which the
vehicle then crossed at 6 m AGL with "0 wires" and exit 0.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from noe.cli import cli

START, GOAL = (36.2894, -84.2291), (36.2972, -84.2235)  # 1 km of the embedded Jacksboro demo
CROSSING = (0.5 * (START[0] + GOAL[0]), 0.5 * (START[1] + GOAL[1]))
N_VERTICES = 245


def regional_export() -> dict:
    """A 70 km line through the route's midpoint, across it, with a tower at every vertex; the crossing
    falls mid-span (between two towers)."""
    heading = np.arctan2(GOAL[0] - START[0], (GOAL[1] - START[1]) * np.cos(np.radians(START[0])))
    across = heading + np.pi / 2
    s = (np.arange(N_VERTICES) - (N_VERTICES - 1) / 2 + 0.5) * 0.0026  # ~290 m spans, half a span off the route
    wiggle = 0.0004 * np.sin(np.arange(N_VERTICES) / 7.0)
    wiggle -= wiggle[N_VERTICES // 2]  # keep the line straight through the crossing
    lat = CROSSING[0] + s * np.sin(across) + wiggle
    lon = CROSSING[1] + s * np.cos(across) / np.cos(np.radians(CROSSING[0]))
    coords = [[round(float(x), 7), round(float(y), 7)] for x, y in zip(lon, lat)]
    line = {"type": "Feature", "id": "way/23845012",
            "properties": {"@id": "way/23845012", "power": "line", "voltage": "500000", "cables": "3",
                           "operator": "TVA", "name": "Norris–Volunteer 500 kV"},
            "geometry": {"type": "LineString", "coordinates": coords}}
    towers = [{"type": "Feature", "id": f"node/{4100000 + i}",
               "properties": {"@id": f"node/{4100000 + i}", "power": "tower", "ref": str(i)},
               "geometry": {"type": "Point", "coordinates": c}} for i, c in enumerate(coords)]
    return {"type": "FeatureCollection", "generator": "overpass-turbo",
            "copyright": "format of an OpenStreetMap export (ODbL); geometry generated for this test",
            "timestamp": "2026-12-01T00:00:00Z", "features": [line, *towers]}


@pytest.mark.slow
def test_a_regional_line_is_clipped_said_and_flown_over_with_the_defaults(tmp_path):
    f = tmp_path / "power.geojson"
    f.write_text(json.dumps(regional_export()))
    out = tmp_path / "run"
    result = CliRunner().invoke(cli, ["fly", "--start", f"{START[0]},{START[1]}", "--goal", f"{GOAL[0]},{GOAL[1]}",
                                      "--obstacles", str(f), "--out", str(out), "--no-plots"])
    assert result.exit_code == 0, result.output
    assert "1 clipped to the terrain" in result.output  # the user is told what happened to the line
    dropped = int(result.output.split(" dropped beyond it")[0].split()[-1])
    summary = json.loads((out / "summary.json").read_text())
    obstacles = summary["settings"]["obstacles"]
    assert obstacles["wires"] >= 1  # the line survives, cut to the terrain
    assert obstacles["cylinders"] + dropped == N_VERTICES  # every tower kept or counted as dropped
    assert summary["obstacles_sensed"] >= 1
    margin = obstacles["wire_margin_m"]
    assert summary["min_obstacle_clearance_m"] >= margin - 0.05, summary["min_obstacle_clearance_m"]
    # it really went over the line: the highest AGL flown is above the default line height (25 m)
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert table[:, header.index("agl")].max() > 25.0

"""Obstacles from files: GeoJSON (RFC 7946, e.g. overpass-turbo exports of OpenStreetMap) and TOML.

GeoJSON (stdlib ``json``; coordinates are [lon, lat] per RFC 7946):

* ``Point`` → a cylinder; ``MultiPoint`` → one cylinder per point.
* ``LineString`` → a wire; ``MultiLineString`` → one wire per part.
* anything else (Polygon, MultiPolygon, GeometryCollection, null geometry)
  is not an obstacle: it is skipped and counted in the report.

Properties (all optional; numbers or strings such as ``"25"``, ``"25 m"``,
``"25m"``, ``"82 ft"``, ``"25;30"`` — the first value is used):

* ``height_m`` (or OSM ``height``) — height above the ground, m;
* ``radius_m`` — cylinders only, m;
* ``sag_m`` — wires only, mid-span sag, m.

Defaults when missing, from the OSM tags (``power``, ``man_made``,
``natural``) — see :data:`CYLINDER_DEFAULTS`, :data:`WIRE_DEFAULTS`:
power=tower 30 m / 3 m radius (a typical high-voltage lattice pylon),
power=pole 10 m / 0.5 m, man_made=mast or tower 40 m / 3 m,
natural=tree 15 m / 3 m, any other point 15 m / 3 m;
power=line 25 m (typical high-voltage line height at the supports),
power=minor_line 10 m, any other line 12 m; sag 0.

Swapped coordinates: a position whose first number is not a longitude the
terrain covers but whose second is (and vice versa for the latitude) is
reported as "looks like [lat, lon] — GeoJSON wants [lon, lat]".

Features beyond the terrain (a regional export is larger than the box
around one route), by ``outside``:

* ``"clip"`` (the default): a wire is cut to the terrain rectangle (shapely's
  overlay, inset by :data:`CLIP_INSET_M`): the spans inside are kept with
  their supports; where a span leaves the terrain a new end support is put
  on the edge, its height above ground interpolated linearly along the span
  (shapely interpolates the z it carries); the sag is kept.  A line that
  leaves and re-enters becomes several wires.  Cylinders beyond are dropped.
* ``"drop"``: a feature with any point beyond is dropped whole.
* ``"error"``: a ConfigError names the first such feature.

Every clip and drop is counted in the :class:`ImportReport`, which the flight
prints: an obstacle never disappears without a line saying so.

TOML obstacle files (and the scenario's ``[obstacles]`` tables)::

    [[cylinder]]
    lat = 46.15 ; lon = -121.49 ; radius_m = 3.0 ; height_m = 20.0
    [[wire]]
    points = [[46.15, -121.50], [46.15, -121.48]]   # [lat, lon] pairs
    heights_m = [20.0, 20.0]     # or height_m = 20.0 for every support
    sag_m = 2.0
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import LineString, MultiLineString

from noe.errors import ConfigError
from noe.obstacles.model import Cylinder, Wire
from noe.text import plural

OUTSIDE_POLICIES = ("clip", "drop", "error")
CLIP_INSET_M = 1.0
"""Clipped wire ends are put this far inside the terrain rectangle (so they stand on the terrain)."""
FAR_KM = 50.0
"""A feature this far from the terrain is not near the route: widening the margin is not the fix."""

CYLINDER_DEFAULTS = {  # (tag, value) → (height_m, radius_m)
    ("power", "tower"): (30.0, 3.0),
    ("power", "pole"): (10.0, 0.5),
    ("power", "portal"): (20.0, 3.0),
    ("man_made", "mast"): (40.0, 3.0),
    ("man_made", "tower"): (40.0, 3.0),
    ("man_made", "communications_tower"): (60.0, 5.0),
    ("natural", "tree"): (15.0, 3.0),
}
CYLINDER_FALLBACK = (15.0, 3.0)
WIRE_DEFAULTS = {
    ("power", "line"): 25.0,
    ("power", "minor_line"): 10.0,
    ("power", "cable"): 10.0,
    ("communication", "line"): 8.0,
    ("aerialway", "cable_car"): 20.0,
}
WIRE_FALLBACK = 12.0
FEET = 0.3048
_NUMBER = re.compile(r"^\s*([-+]?\d+(?:[.,]\d+)?)\s*(m|meters?|metres?|ft|feet|')?\s*$", re.IGNORECASE)


@dataclass
class ImportReport:
    """What an import made of a file: obstacles kept, features skipped (by geometry type) and dropped."""

    source: str
    cylinders: int = 0
    wires: int = 0
    skipped: Counter = field(default_factory=Counter)
    dropped_outside: int = 0
    clipped: int = 0  # wires cut to the terrain (each may give several wires)
    defaults_used: int = 0

    def describe(self) -> str:
        skip = ", ".join(f"{n} {k}" for k, n in sorted(self.skipped.items())) or "none"
        return (f"{self.source}: {plural(self.cylinders, 'cylinder')}, {plural(self.wires, 'wire')} kept; "
                f"{self.clipped} clipped to the terrain, {self.dropped_outside} dropped beyond it; "
                f"skipped (not obstacles): {skip}; defaults used for {self.defaults_used}")


def parse_length(value, where: str) -> float | None:
    """A length in m from a number or a string like '25', '25 m', '82 ft', '25;30' (None if absent)."""
    if value is None:
        return None
    if isinstance(value, bool):
        raise ConfigError(f"{where} must be a length in m, got {value!r}")
    if isinstance(value, (int, float)):
        v = float(value)
    elif isinstance(value, str):
        first = value.split(";")[0]
        m = _NUMBER.match(first)
        if not m:
            raise ConfigError(f"{where} must be a length like 25, '25', '25 m' or '82 ft', got {value!r}")
        v = float(m.group(1).replace(",", "."))
        unit = (m.group(2) or "m").lower()
        if unit in ("ft", "feet", "'"):
            v *= FEET
    else:
        raise ConfigError(f"{where} must be a length in m, got {value!r}")
    if not math.isfinite(v) or v < 0:
        raise ConfigError(f"{where} must be a non-negative length, got {value!r}")
    return v


def _tag_default(props: dict, table: dict, fallback):
    for (k, v), d in table.items():
        if str(props.get(k, "")).strip().lower() == v:
            return d, f"{k}={v}"
    return fallback, None


def _label(props: dict, index: int) -> str:
    name = props.get("name") or props.get("@id") or props.get("id") or props.get("ref")
    return f"feature {index}" + (f" ({name})" if name else "")


class _Locator:
    """lon/lat → local (n, e) with a check against the terrain's lon/lat extent."""

    def __init__(self, frame, terrain):
        self.frame, self.terrain = frame, terrain
        n0, n1, e0, e1 = terrain.bounds
        nn, ee = np.meshgrid(np.linspace(n0, n1, 5), np.linspace(e0, e1, 5))
        lat, lon = frame.to_geodetic(nn.ravel(), ee.ravel())
        self.lat_range = (float(np.min(lat)), float(np.max(lat)))
        self.lon_range = (float(np.min(lon)), float(np.max(lon)))

    def _in(self, v, rng, pad=0.02):
        return rng[0] - pad <= v <= rng[1] + pad

    def local(self, pos, where: str):
        if not isinstance(pos, (list, tuple)) or len(pos) < 2 or not all(
                isinstance(c, (int, float)) and not isinstance(c, bool) for c in pos[:2]):
            raise ConfigError(f"{where}: a position must be [lon, lat] numbers, got {pos!r}")
        lon, lat = float(pos[0]), float(pos[1])
        if not (-180.0 <= lon <= 360.0 and -90.0 <= lat <= 90.0) or not (
                self._in(lon, self.lon_range) and self._in(lat, self.lat_range)):
            if self._in(lat, self.lon_range) and self._in(lon, self.lat_range):
                raise ConfigError(
                    f"{where}: position {list(pos[:2])} looks like [lat, lon] — GeoJSON (RFC 7946) wants "
                    f"[lon, lat]; swap the coordinates in the file")
            if not (-90.0 <= lat <= 90.0):
                raise ConfigError(f"{where}: latitude {lat} is out of range "
                                  f"(is the file [lat, lon]? GeoJSON wants [lon, lat])")
        n, e = self.frame.to_local(lat, lon)
        return float(n), float(e)

    def inside(self, ne_points) -> bool:
        pts = np.asarray(ne_points, dtype=float).reshape(-1, 2)
        return bool(np.all(self.terrain.contains(pts[:, 0], pts[:, 1])))


def _distance_km(terrain, ne_points) -> float:
    """Plan distance (km) from the farthest of the points to the terrain rectangle."""
    n0, n1, e0, e1 = terrain.bounds
    pts = np.asarray(ne_points, dtype=float).reshape(-1, 2)
    dn = np.maximum(np.maximum(n0 - pts[:, 0], pts[:, 0] - n1), 0.0)
    de = np.maximum(np.maximum(e0 - pts[:, 1], pts[:, 1] - e1), 0.0)
    return float(np.max(np.hypot(dn, de))) / 1000.0


def _outside_message(where: str, terrain, ne_points) -> str:
    km = _distance_km(terrain, ne_points)
    head = f"{where} lies outside the terrain (local bounds {tuple(round(b) for b in terrain.bounds)} m)"
    if km > FAR_KM:
        return (f"{head}, {km:.0f} km from it: it is not near this route, so widening margin_m cannot help; "
                f"clip such features (outside = \"clip\", the default) or remove it from the file")
    return (f"{head}, {km:.1f} km from it; widen [terrain] margin_m (--margin-m), or clip such features "
            f"(outside = \"clip\", the default)")


def clip_wire_parts(pts_ne, heights_m, terrain) -> list[tuple[tuple, tuple]]:
    """A wire polyline cut to the terrain rectangle: [(points_ne, heights_m), …], one per piece inside.

    Heights above ground ride along as z, which shapely interpolates linearly where a span is cut."""
    n0, n1, e0, e1 = terrain.bounds
    line = LineString([(n, e, h) for (n, e), h in zip(pts_ne, heights_m)])
    cut = shapely.clip_by_rect(line, n0 + CLIP_INSET_M, e0 + CLIP_INSET_M, n1 - CLIP_INSET_M, e1 - CLIP_INSET_M)
    pieces = list(cut.geoms) if isinstance(cut, MultiLineString) else [cut]
    out = []
    for piece in pieces:
        if not isinstance(piece, LineString) or piece.is_empty or piece.length < 1e-3:
            continue  # a touch at a corner or an edge: nothing to fly over
        coords = np.asarray(piece.coords)
        out.append((tuple((float(n), float(e)) for n, e, _ in coords), tuple(float(h) for h in coords[:, 2])))
    return out


def obstacles_from_geojson(doc: dict, frame, terrain, *, outside: str = "clip", source: str = "GeoJSON"):
    """(obstacles, ImportReport) from a parsed GeoJSON object (FeatureCollection, Feature or geometry)."""
    if outside not in OUTSIDE_POLICIES:
        raise ConfigError(f"outside must be one of {', '.join(OUTSIDE_POLICIES)}, got {outside!r}")
    if not isinstance(doc, dict) or "type" not in doc:
        raise ConfigError(f"{source}: not a GeoJSON object (no 'type')")
    if doc["type"] == "FeatureCollection":
        feats = doc.get("features")
        if not isinstance(feats, list):
            raise ConfigError(f"{source}: FeatureCollection without a 'features' list")
    elif doc["type"] == "Feature":
        feats = [doc]
    else:
        feats = [{"type": "Feature", "geometry": doc, "properties": {}}]
    loc = _Locator(frame, terrain)
    report = ImportReport(source=source)
    out = []
    for i, feat in enumerate(feats):
        if not isinstance(feat, dict):
            raise ConfigError(f"{source}: feature {i} is not an object")
        props = feat.get("properties") or {}
        if not isinstance(props, dict):
            props = {}
        if isinstance(props.get("tags"), dict):  # overpass "out geom" style nesting
            props = {**props["tags"], **{k: v for k, v in props.items() if k != "tags"}}
        geom = feat.get("geometry")
        gtype = geom.get("type") if isinstance(geom, dict) else None
        label = f"{source} {_label(props, i)}"
        if gtype in ("Point", "MultiPoint"):
            coords = [geom.get("coordinates")] if gtype == "Point" else list(geom.get("coordinates") or [])
            (d_h, d_r), tag = _tag_default(props, CYLINDER_DEFAULTS, CYLINDER_FALLBACK)
            height = parse_length(props.get("height_m", props.get("height")), f"{label} height")
            radius = parse_length(props.get("radius_m"), f"{label} radius_m")
            if height is None or radius is None:
                report.defaults_used += 1
            kind = tag.split("=")[1] if tag else "obstacle"
            for pos in coords:
                ne = loc.local(pos, label)
                if not loc.inside(ne):
                    if outside == "error":
                        raise ConfigError(_outside_message(label, terrain, ne))
                    report.dropped_outside += 1
                    continue
                out.append(Cylinder(ne[0], ne[1], radius if radius is not None else d_r,
                                    height if height is not None else d_h, kind=kind, name=_label(props, i)))
                report.cylinders += 1
        elif gtype in ("LineString", "MultiLineString"):
            parts = [geom.get("coordinates")] if gtype == "LineString" else list(geom.get("coordinates") or [])
            d_h, tag = _tag_default(props, WIRE_DEFAULTS, WIRE_FALLBACK)
            height = parse_length(props.get("height_m", props.get("height")), f"{label} height")
            sag = parse_length(props.get("sag_m"), f"{label} sag_m") or 0.0
            if height is None:
                report.defaults_used += 1
            kind = tag.split("=")[1] if tag else "wire"
            for part in parts:
                if not isinstance(part, list) or len(part) < 2:
                    raise ConfigError(f"{label}: a wire needs at least 2 points, got {part!r}")
                pts = [loc.local(pos, label) for pos in part]
                h = height if height is not None else d_h
                pieces = [(tuple(pts), tuple([h] * len(pts)))]
                if not loc.inside(pts):
                    if outside == "error":
                        raise ConfigError(_outside_message(label, terrain, pts))
                    if outside == "drop":
                        report.dropped_outside += 1
                        continue
                    pieces = clip_wire_parts(pts, pieces[0][1], terrain)
                    if pieces:
                        report.clipped += 1
                    else:
                        report.dropped_outside += 1  # wholly beyond the terrain
                for k, (piece_pts, piece_h) in enumerate(pieces):
                    name = _label(props, i) + (f" part {k + 1}" if len(pieces) > 1 else "")
                    out.append(Wire(piece_pts, piece_h, sag_m=sag, kind=kind, name=name))
                    report.wires += 1
        else:
            report.skipped[gtype or "no geometry"] += 1
    return out, report


def _parse_file(p: Path, parse, errors, kind: str):
    """The parsed content of obstacle file ``p``, or ConfigError naming it and the problem."""
    if not p.is_file():
        raise ConfigError(f"obstacle file {str(p)!r} does not exist")
    try:
        return parse(p.read_text())
    except errors as exc:
        raise ConfigError(f"obstacle file {str(p)!r} is not valid {kind}: {exc}") from None


def load_geojson(path, frame, terrain, *, outside: str = "clip"):
    p = Path(path)
    doc = _parse_file(p, json.loads, (json.JSONDecodeError, UnicodeDecodeError), "JSON")
    return obstacles_from_geojson(doc, frame, terrain, outside=outside, source=p.name)


def _num(table: dict, key: str, where: str, default=None) -> float:
    if key not in table:
        if default is None:
            raise ConfigError(f"{where} needs {key}")
        return default
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where} {key} must be a number, got {v!r}")
    return float(v)


CYLINDER_KEYS = {"lat", "lon", "radius_m", "height_m", "kind", "name"}
WIRE_KEYS = {"points", "heights_m", "height_m", "sag_m", "kind", "name"}


def obstacles_from_tables(cylinders, wires, frame, terrain, source: str = "[obstacles]"):
    """Obstacles from TOML-style tables (lat/lon in degrees), strictly checked."""
    loc = _Locator(frame, terrain)
    out = []
    for i, c in enumerate(cylinders or []):
        where = f"{source} cylinder {i}"
        if not isinstance(c, dict):
            raise ConfigError(f"{where} must be a table, got {c!r}")
        bad = set(c) - CYLINDER_KEYS
        if bad:
            raise ConfigError(f"unknown key(s) {sorted(bad)} in {where}; allowed: {sorted(CYLINDER_KEYS)}")
        n, e = loc.local([_num(c, "lon", where), _num(c, "lat", where)], where)
        if not loc.inside((n, e)):
            raise ConfigError(_outside_message(where, terrain, (n, e)))
        out.append(Cylinder(n, e, _num(c, "radius_m", where, 3.0), _num(c, "height_m", where, 15.0),
                            kind=str(c.get("kind", "tree")), name=str(c.get("name", f"cylinder {i}"))))
    for i, w in enumerate(wires or []):
        where = f"{source} wire {i}"
        if not isinstance(w, dict):
            raise ConfigError(f"{where} must be a table, got {w!r}")
        bad = set(w) - WIRE_KEYS
        if bad:
            raise ConfigError(f"unknown key(s) {sorted(bad)} in {where}; allowed: {sorted(WIRE_KEYS)}")
        pts_ll = w.get("points")
        if not isinstance(pts_ll, list) or len(pts_ll) < 2:
            raise ConfigError(f"{where} needs points = [[lat, lon], …] with at least 2 supports, got {pts_ll!r}")
        pts = []
        for pt in pts_ll:
            if not isinstance(pt, list) or len(pt) != 2:
                raise ConfigError(f"{where} points must be [lat, lon] pairs, got {pt!r}")
            pts.append(loc.local([pt[1], pt[0]], where))
        if not loc.inside(pts):
            raise ConfigError(_outside_message(where, terrain, pts))
        if "heights_m" in w:
            hs = w["heights_m"]
            if not isinstance(hs, list) or not all(isinstance(h, (int, float)) and not isinstance(h, bool) for h in hs):
                raise ConfigError(f"{where} heights_m must be a list of numbers, got {hs!r}")
            heights = tuple(float(h) for h in hs)
        else:
            heights = (_num(w, "height_m", where, WIRE_FALLBACK),) * len(pts)
        out.append(Wire(tuple(pts), heights, sag_m=_num(w, "sag_m", where, 0.0), kind=str(w.get("kind", "wire")),
                        name=str(w.get("name", f"wire {i}"))))
    return out


def load_obstacle_toml(path, frame, terrain):
    p = Path(path)
    doc = _parse_file(p, tomllib.loads, (tomllib.TOMLDecodeError, UnicodeDecodeError), "TOML")
    bad = set(doc) - {"cylinder", "wire"}
    if bad:
        raise ConfigError(f"obstacle file {p.name}: unknown table(s) {sorted(bad)}; allowed: cylinder, wire")
    return obstacles_from_tables(doc.get("cylinder"), doc.get("wire"), frame, terrain, source=p.name)


def load_obstacle_file(path, frame, terrain, *, outside: str = "clip"):
    """GeoJSON (.geojson/.json) or TOML (.toml) → (obstacles, report or None)."""
    suffix = Path(path).suffix.lower()
    if suffix in (".geojson", ".json"):
        return load_geojson(path, frame, terrain, outside=outside)
    if suffix == ".toml":
        obs = load_obstacle_toml(path, frame, terrain)
        return obs, None
    raise ConfigError(f"obstacle file {str(path)!r}: expected .geojson, .json or .toml")

"""Obstacles (thesis ch. 6): geometry, import, random fields, sensing and avoidance constraints.

* :mod:`noe.obstacles.model` — :class:`Cylinder` (trees, poles, towers) and
  :class:`Wire` (spans with sag), placed on a terrain, with clearances;
* :mod:`noe.obstacles.io` — GeoJSON (OpenStreetMap/overpass exports) and TOML;
* :mod:`noe.obstacles.random` — seeded fields along a route (Fig. 6-1);
* :mod:`noe.obstacles.sensing` — :class:`RangeSensor` (150 m, remembered);
* :mod:`noe.obstacles.avoidance` — go-over / go-around as MPC output rows
  and reference shaping (:class:`ObstacleAvoidance`).
"""

from noe.obstacles.avoidance import LATERAL_METHODS, AvoidanceConfig, ObstacleAvoidance, derived_lead_m
from noe.obstacles.io import (
    ImportReport,
    load_geojson,
    load_obstacle_file,
    obstacles_from_geojson,
    obstacles_from_tables,
)
from noe.obstacles.model import Cylinder, ObstacleSet, Wire, place, plan_distance
from noe.obstacles.random import random_obstacles
from noe.obstacles.sensing import DEFAULT_SENSOR_RANGE_M, RangeSensor, Sensor

__all__ = [
    "DEFAULT_SENSOR_RANGE_M",
    "LATERAL_METHODS",
    "AvoidanceConfig",
    "Cylinder",
    "ImportReport",
    "ObstacleAvoidance",
    "ObstacleSet",
    "RangeSensor",
    "Sensor",
    "Wire",
    "derived_lead_m",
    "load_geojson",
    "load_obstacle_file",
    "obstacles_from_geojson",
    "obstacles_from_tables",
    "place",
    "plan_distance",
    "random_obstacles",
]

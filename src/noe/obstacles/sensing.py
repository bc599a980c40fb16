"""What the controller knows about obstacles (thesis ch. 6: a 150 m sensing radius).

A sensor turns the true obstacle set and the vehicle's position into the
list of obstacles the guidance may use.  The interface is two methods, so a
ray-cast LIDAR (occlusion by terrain, field of view, false returns) can
replace :class:`RangeSensor` without touching the guidance::

    sensor.reset()
    sensor.update(position_neh, t) -> list of newly seen obstacles
    sensor.known -> list of every obstacle seen so far (remembered)
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from noe.errors import ConfigError
from noe.obstacles.model import plan_distance

DEFAULT_SENSOR_RANGE_M = 150.0
"""Thesis §6: obstacle information within a 150 m radius of the vehicle."""


class Sensor(Protocol):
    known: list

    def reset(self) -> None: ...

    def update(self, position_neh, t: float) -> list: ...


class RangeSensor:
    """Perfect detection of every obstacle whose nearest point is within ``range_m`` horizontally.

    Seen obstacles are remembered (``known``); the rest do not exist for the guidance.
    """

    def __init__(self, obstacles, range_m: float = DEFAULT_SENSOR_RANGE_M):
        if not (math.isfinite(range_m) and range_m > 0):
            raise ConfigError(f"sensor range must be a positive number of m, got {range_m}")
        self.obstacles = list(obstacles)
        self.range_m = float(range_m)
        self.reset()

    def reset(self) -> None:
        self._seen = np.zeros(len(self.obstacles), dtype=bool)
        self.known: list = []
        self.first_seen_t: list[float] = []

    def update(self, position_neh, t: float = 0.0) -> list:
        new = []
        n, e = float(position_neh[0]), float(position_neh[1])
        for i, ob in enumerate(self.obstacles):
            if not self._seen[i] and float(plan_distance(ob, n, e)) <= self.range_m:
                self._seen[i] = True
                self.known.append(ob)
                self.first_seen_t.append(float(t))
                new.append(ob)
        return new

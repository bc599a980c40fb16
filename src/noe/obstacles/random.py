"""Random obstacle fields along a route (thesis Fig. 6-1), from an explicit numpy Generator.

The mix: ``count`` obstacles, each a wire with probability ``wire_fraction``
(default 0.3), otherwise a tree.  All lie in a corridor of width
``corridor_m`` centred on the start→goal line, between ``keep_clear_m`` after
the start and before the goal.

* trees: centre uniform in the corridor, radius U(2, 5) m, height
  U(10, 25) m; a new tree is re-drawn (up to 50 times) if its safe circle
  (radius + ``spacing_m``) overlaps another tree's, so that the gaps between
  trees stay flyable;
* wires: a straight span crossing the whole corridor at an angle U(−30°, 30°)
  to the perpendicular of the route, centred at a uniform along-track
  position, supports ``corridor_m/2 + 50 m`` either side of the route, heights
  U(10, 20) m above the ground at each support, sag U(0, 2) m; wires keep
  ``wire_spacing_m`` along-track from each other and from trees.
"""

from __future__ import annotations

import math

import numpy as np

from noe.errors import ConfigError
from noe.obstacles.model import Cylinder, Wire


def random_obstacles(terrain, start_ne, goal_ne, count: int, rng: np.random.Generator, *, corridor_m: float = 200.0,
                     wire_fraction: float = 0.3, keep_clear_m: float = 100.0, spacing_m: float = 25.0,
                     wire_spacing_m: float = 80.0) -> list:
    """``count`` obstacles in the corridor along start→goal (see module docstring)."""
    if not isinstance(count, (int, np.integer)) or count < 0:
        raise ConfigError(f"random obstacle count must be a non-negative integer, got {count!r}")
    if not (math.isfinite(corridor_m) and corridor_m > 0):
        raise ConfigError(f"corridor width must be positive, got {corridor_m} m")
    a, b = np.asarray(start_ne, float), np.asarray(goal_ne, float)
    L = float(np.hypot(*(b - a)))
    u = (b - a) / L
    r = np.array([-u[1], u[0]])
    lo, hi = keep_clear_m, L - keep_clear_m
    if hi <= lo:
        raise ConfigError(f"the route ({L:.0f} m) is too short for obstacles {keep_clear_m:.0f} m clear of both ends")
    trees: list[Cylinder] = []
    wires_at: list[float] = []
    out: list = []
    for i in range(count):
        for _ in range(50):
            s = float(rng.uniform(lo, hi))
            if rng.random() < wire_fraction:
                if any(abs(s - w) < wire_spacing_m for w in wires_at) or any(
                        abs(s - float(u @ (np.array([t.n, t.e]) - a))) < wire_spacing_m / 2 for t in trees):
                    continue
                ang = math.radians(float(rng.uniform(-30.0, 30.0)))
                half = corridor_m / 2 + 50.0
                d = r * math.cos(ang) + u * math.sin(ang)
                c = a + s * u
                pts = (tuple(c - half * d), tuple(c + half * d))
                if not bool(np.all(terrain.contains(np.array([pts[0][0], pts[1][0]]),
                                                    np.array([pts[0][1], pts[1][1]])))):
                    continue
                hs = tuple(float(v) for v in rng.uniform(10.0, 20.0, 2))
                out.append(Wire(pts, hs, sag_m=float(rng.uniform(0.0, 2.0)), kind="wire", name=f"wire {i}"))
                wires_at.append(s)
                break
            c = a + s * u + float(rng.uniform(-corridor_m / 2, corridor_m / 2)) * r
            rad = float(rng.uniform(2.0, 5.0))
            if any(math.hypot(c[0] - t.n, c[1] - t.e) < rad + t.radius_m + 2 * spacing_m for t in trees):
                continue
            if any(abs(s - w) < wire_spacing_m / 2 for w in wires_at):
                continue
            if not bool(terrain.contains(c[0], c[1])):
                continue
            tree = Cylinder(float(c[0]), float(c[1]), rad, float(rng.uniform(10.0, 25.0)),
                            kind="tree", name=f"tree {i}")
            trees.append(tree)
            out.append(tree)
            break
    return out

"""Reference trajectories over the prediction horizon (thesis §3.1, §3.3).

Two lateral forms, both sampled every control step at the nominal speed, with
altitude = terrain + AGL under the samples and ψ from successive points
(eq. 13).  Sample k = 0 is the current time; k = 1 … N_P are the times at
which the MPC's predicted outputs are compared with it.

* :class:`StraightLineReference` — the thesis': a straight line redrawn at
  every update from the vehicle's current position to the goal.  A heading
  error becomes a jump of the ψ reference, and a drift off the route (wind) is
  never corrected: the line is redrawn from wherever the vehicle is.
* :class:`RouteLineReference` — the route line itself (start → goal, fixed),
  joined from the vehicle's current position and course by a feasible turn:
  a kinematic path at the nominal speed whose course χ follows the
  vector-field guidance law of Nelson, Barber, McLain and Beard (*Vector field
  path following for miniature air vehicles*, IEEE T-RO 23(3), 2007),

      χ_d = χ_line − χ_∞ (2/π) atan(d / L),

  (d the signed cross-track distance, χ_∞ the approach angle, L its length
  scale) at a turn rate limited by the bank limit, |χ̇| ≤ g tan φ_max / V, and
  approached with time constant τ.  So a large heading error or a corner is
  flown as a bank-limited, rate-limited turn, and a cross-track error is
  corrected back onto the line.

  Near the goal L shrinks with the along-track distance r still to go:
  L(r) = clip(r / 3, GOAL_APPROACH_MIN_M, L).  For a small offset the field
  gives ḋ ≈ −V k d / L with k = 2χ_∞/π (2/3 at 60°), so d decays as
  exp(−k s / L) with the distance s flown; with a fixed L an offset left by a
  go-around 100 m before the goal (17 m at 45 kts, L = 116 m) is still 10 m at
  the goal, outside its capture radius.  With L = r/3, d ln d / dr = 3k / r,
  so d(r) = d₀ (r / r₀)^(3k) — (r/r₀)² at 60°, down to r = 3·GOAL_APPROACH_MIN_M,
  then exponential on that length: a 17 m offset 100 m out is 0.8 m at the goal.
  That is the field without the course lag τ; with τ = 1.5 s at 45 kts the walk
  overshoots a little (−1.4 m at the goal from the same start).  On legs shorter
  than 3L the shrink acts from the leg's start, and in a mission at every
  intermediate waypoint (each leg's goal).
"""

from __future__ import annotations

import enum
import inspect
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np

from noe.errors import ConfigError

END_MODES = ("through", "stop")
GOAL_APPROACH_FRACTION = 1.0 / 3.0  # L ≤ this fraction of the along-track distance to the goal (module docstring)
GOAL_APPROACH_MIN_M = 20.0  # … but never below this (m): the field's gain stays finite past the goal


def reach_in_bounds(bounds, start, unit) -> float:
    """Largest s ≥ 0 with start + s·unit inside the (n_min, n_max, e_min, e_max) rectangle
    (kept a millionth of its size inside the edges, so terrain queries there succeed)."""
    n_min, n_max, e_min, e_max = bounds
    inset = 1e-6 * max(n_max - n_min, e_max - e_min)
    reach = math.inf
    for coord, lo, hi, d in ((start[0], n_min, n_max, unit[0]), (start[1], e_min, e_max, unit[1])):
        if d > 1e-12:
            reach = min(reach, (hi - inset - coord) / d)
        elif d < -1e-12:
            reach = min(reach, (lo + inset - coord) / d)
    return max(reach, 0.0)


def accepts_course(reference) -> bool:
    """True when ``reference.sample`` takes the vehicle's ``course`` (turn-limited references do)."""
    return "course" in inspect.signature(reference.sample).parameters


class Output(enum.IntEnum):
    """The tracked outputs y = [n, e, h, ψ] (column order everywhere: reference, errors, S)."""

    N = 0
    E = 1
    H = 2
    PSI = 3

if TYPE_CHECKING:
    from noe.terrain import TerrainSurface


@dataclass(frozen=True)
class ReferenceHorizon:
    """Reference samples k = 0 … N_P: position (m, NED plane), altitude h (m MSL), ψ (rad)."""

    n: np.ndarray
    e: np.ndarray
    h: np.ndarray
    psi: np.ndarray
    terrain: np.ndarray  # terrain elevation under (n, e), m MSL

    def outputs(self) -> np.ndarray:
        """Stacked tracked outputs [n, e, h, ψ], shape (N_P + 1, 4)."""
        return np.column_stack([self.n, self.e, self.h, self.psi])

    def output_row(self, k: int) -> np.ndarray:
        """Sample k of :meth:`outputs` (4,): [n, e, h, ψ], without stacking the whole horizon."""
        return np.array([self.n[k], self.e[k], self.h[k], self.psi[k]])


class StraightLineReference:
    """Straight line from the current position to the goal, redrawn every update.

    ``end`` decides what the samples do past the goal: ``"through"`` (default)
    continues along the same line so the controller is never asked for an
    impossible stop (the run ends inside a capture radius instead);
    ``"stop"`` clamps the samples at the goal, as a hover-at-goal mission would.
    Either way samples never leave the terrain surface: they are clamped at its edge.
    """

    def __init__(self, terrain: TerrainSurface, goal_ne, speed_mps: float, agl_m: float, end: str = "through"):
        if not speed_mps > 0.0 or not math.isfinite(speed_mps):
            raise ConfigError(f"nominal speed must be a positive number of m/s, got {speed_mps}")
        if end not in END_MODES:
            raise ConfigError(f"reference end mode must be one of {END_MODES}, got {end!r}")
        self.terrain = terrain
        self.goal = np.asarray(goal_ne, dtype=float)
        self.speed = float(speed_mps)
        self.agl = float(agl_m)
        self.end = end

    def direction(self, position_ne) -> tuple[np.ndarray, float]:
        """Unit vector from ``position_ne`` to the goal and the distance to it (m)."""
        delta = self.goal - np.asarray(position_ne, dtype=float)
        dist = float(np.hypot(*delta))
        if dist < 1e-9:
            return np.array([1.0, 0.0]), 0.0
        return delta / dist, dist

    def _reach_in_bounds(self, start: np.ndarray, unit: np.ndarray) -> float:
        """Largest s ≥ 0 with start + s·unit inside the terrain's (n, e) rectangle."""
        return reach_in_bounds(self.terrain.bounds, start, unit)

    def sample(self, position_ne, n_steps: int, dt: float) -> ReferenceHorizon:
        """Reference at k = 0 … n_steps, k·dt seconds ahead of now."""
        start = np.asarray(position_ne, dtype=float)
        unit, dist = self.direction(start)
        s = np.arange(n_steps + 1) * (self.speed * dt)
        if self.end == "stop":
            s = np.minimum(s, dist)
        s = np.minimum(s, self._reach_in_bounds(start, unit))
        n = start[0] + s * unit[0]
        e = start[1] + s * unit[1]
        ground = self.terrain.elevation(n, e)
        psi = np.full(n_steps + 1, math.atan2(unit[1], unit[0]))  # eq. 13 on a straight line
        return ReferenceHorizon(n=n, e=e, h=ground + self.agl, psi=psi, terrain=ground)


class RouteLineReference:
    """The fixed route line start → goal, joined by a bank- and rate-limited turn (module docstring).

    ``sample(position_ne, n_steps, dt, course=None)``: ``course`` (rad) is the vehicle's current course
    over the ground (or heading when hovering); without it the path starts along the desired course.
    """

    def __init__(self, terrain: TerrainSurface, start_ne, goal_ne, speed_mps: float, agl_m: float, *,
                 bank_limit_rad: float = math.radians(25.0), approach_rad: float = math.radians(60.0),
                 approach_length_m: float | None = None, tau_s: float = 1.5, g: float = 9.80665):
        if not speed_mps > 0.0 or not math.isfinite(speed_mps):
            raise ConfigError(f"nominal speed must be a positive number of m/s, got {speed_mps}")
        if not 0.0 < bank_limit_rad < math.radians(80.0):
            raise ConfigError(f"bank limit must be in (0°, 80°), got {math.degrees(bank_limit_rad):g}°")
        self.terrain = terrain
        self.start = np.asarray(start_ne, dtype=float)
        self.goal = np.asarray(goal_ne, dtype=float)
        delta = self.goal - self.start
        length = float(np.hypot(*delta))
        if length < 1e-6:
            raise ConfigError("the route line needs distinct start and goal points")
        self.unit = delta / length
        self.leg_m = length
        self.chi_line = math.atan2(self.unit[1], self.unit[0])
        self.speed = float(speed_mps)
        self.agl = float(agl_m)
        self.turn_rate = g * math.tan(bank_limit_rad) / self.speed  # rad/s at the bank limit
        self.chi_inf = float(approach_rad)
        # L: the course reaches ~χ_∞/2 off the line at d = L; a turn radius or 3 s of flight, whichever is larger
        self.length_m = approach_length_m or max(self.speed / self.turn_rate, 3.0 * self.speed)
        self.tau = float(tau_s)

    def cross_track(self, position_ne) -> float:
        """Signed distance (m) of a point from the route line, positive to the right of its direction."""
        rel = np.asarray(position_ne, dtype=float) - self.start
        return float(-rel[0] * self.unit[1] + rel[1] * self.unit[0])

    def along_track(self, position_ne) -> float:
        """Distance (m) of a point along the route line from the start."""
        rel = np.asarray(position_ne, dtype=float) - self.start
        return float(rel[0] * self.unit[0] + rel[1] * self.unit[1])

    def approach_length(self, remaining_m: float) -> float:
        """The field's L (m) with ``remaining_m`` still to go along the line to the goal (module docstring)."""
        return min(max(remaining_m * GOAL_APPROACH_FRACTION, GOAL_APPROACH_MIN_M), self.length_m)

    def desired_course(self, d: float, remaining_m: float = math.inf) -> float:
        """χ_d (rad) at cross-track distance d (m), ``remaining_m`` before the goal: the field toward the line."""
        return self.chi_line - self.chi_inf * (2.0 / math.pi) * math.atan(d / self.approach_length(remaining_m))

    def sample(self, position_ne, n_steps: int, dt: float, course: float | None = None) -> ReferenceHorizon:
        """Reference at k = 0 … n_steps, k·dt seconds ahead of now."""
        p = np.asarray(position_ne, dtype=float).copy()
        n, e, psi = np.empty(n_steps + 1), np.empty(n_steps + 1), np.empty(n_steps + 1)
        if course is None:
            chi = self.desired_course(self.cross_track(p), self.leg_m - self.along_track(p))
        else:
            chi = float(course)
        step, max_turn = self.speed * dt, self.turn_rate * dt
        n_min, n_max, e_min, e_max = self.terrain.bounds
        inset = 1e-6 * max(n_max - n_min, e_max - e_min)  # queries exactly on the edge may fail
        n_min, n_max, e_min, e_max = n_min + inset, n_max - inset, e_min + inset, e_max - inset
        _walk_course(p[0], p[1], chi, self.start[0], self.start[1], self.unit[0], self.unit[1], self.chi_line,
                     self.chi_inf, self.length_m, self.leg_m, self.tau, dt, step, max_turn, n_min, n_max, e_min, e_max,
                     n, e, psi)
        psi = np.unwrap(psi)
        ground = self.terrain.elevation(n, e)
        return ReferenceHorizon(n=n, e=e, h=ground + self.agl, psi=psi, terrain=ground)


@numba.njit(cache=True)
def _walk_course(pn, pe, chi, sn, se, un, ue, chi_line, chi_inf, length_m, leg_m, tau, dt, step, max_turn,
                 n_min, n_max, e_min, e_max, n, e, psi):  # pragma: no cover - compiled
    """RouteLineReference's path: n, e, psi[k] (m, m, rad) for k = 0 … len − 1 from (pn, pe) at course chi.

    The course follows the vector field χ_d(d) = χ_line − χ_∞ (2/π) atan(d/L(r)) with time constant τ (s)
    at |Δχ| ≤ max_turn per step, r = leg_m − the along-track distance (``approach_length``, written out);
    each step moves ``step`` (m) along it, held inside the rectangle.
    """
    for k in range(n.size):
        n[k], e[k], psi[k] = pn, pe, chi
        d = -(pn - sn) * ue + (pe - se) * un
        remaining = leg_m - ((pn - sn) * un + (pe - se) * ue)
        length = min(max(remaining * GOAL_APPROACH_FRACTION, GOAL_APPROACH_MIN_M), length_m)
        chi_d = chi_line - chi_inf * (2.0 / math.pi) * math.atan(d / length)
        err = (chi_d - chi + math.pi) % (2.0 * math.pi) - math.pi
        chi += min(max(err * dt / tau, -max_turn), max_turn)
        pn = min(max(pn + step * math.cos(chi), n_min), n_max)
        pe = min(max(pe + step * math.sin(chi), e_min), e_max)

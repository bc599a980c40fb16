"""The route-line reference's compiled path equals its recursion written out in Python, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from noe.guidance.reference import RouteLineReference
from noe.terrain import Flat


def python_walk(ref: RouteLineReference, position, n_steps: int, dt: float, chi: float):
    """The recursion of the module docstring, one step at a time (the compiled kernel's specification)."""
    p = np.asarray(position, dtype=float).copy()
    out = []
    step, max_turn = ref.speed * dt, ref.turn_rate * dt
    n_min, n_max, e_min, e_max = ref.terrain.bounds
    inset = 1e-6 * max(n_max - n_min, e_max - e_min)
    n_min, n_max, e_min, e_max = n_min + inset, n_max - inset, e_min + inset, e_max - inset
    for _ in range(n_steps + 1):
        out.append((p[0], p[1], chi))
        chi_d = ref.desired_course(ref.cross_track(p), ref.leg_m - ref.along_track(p))
        err = (chi_d - chi + math.pi) % (2.0 * math.pi) - math.pi
        chi += min(max(err * dt / ref.tau, -max_turn), max_turn)
        p[0] = min(max(p[0] + step * math.cos(chi), n_min), n_max)
        p[1] = min(max(p[1] + step * math.sin(chi), e_min), e_max)
    n, e, psi = (np.array(c) for c in zip(*out))
    return n, e, np.unwrap(psi)


@pytest.mark.parametrize("case", range(6))
def test_compiled_path_is_the_python_recursion(case):
    rng = np.random.default_rng(case)
    terrain = Flat(100.0, bounds=(-3000.0, 3000.0, -3000.0, 3000.0))
    goal = rng.uniform(-2500.0, 2500.0, 2)
    ref = RouteLineReference(terrain, (0.0, 0.0), goal, rng.uniform(5.0, 25.0), 6.0)
    position = rng.uniform(-400.0, 400.0, 2) if case < 5 else np.array([2990.0, -2990.0])  # last: at the edge
    chi = float(rng.uniform(-math.pi, math.pi))
    h = ref.sample(position, 200, 0.05, course=chi)
    n, e, psi = python_walk(ref, position, 200, 0.05, chi)
    assert np.array_equal(h.n, n) and np.array_equal(h.e, e) and np.array_equal(h.psi, psi)
    assert np.ptp(h.psi) > 0.05 or case == 5  # the course turned (the recursion was exercised)


def test_goal_approach_closes_the_offset_as_the_square_of_the_distance_left():
    """Near the goal L = r/3, so a small offset decays as d(r) = d0 (r / r0)^(3k), k = 2χ_∞/π (module docstring).

    With τ = dt the course is χ_d at every step (no lag: the closed form is for the field itself), and at 5 m/s
    the 0.25 m steps make the recursion's Euler error small; a fixed L would leave exp(−k Δs / L) instead.
    """
    terrain = Flat(0.0, bounds=(-3000.0, 3000.0, -3000.0, 3000.0))
    ref = RouteLineReference(terrain, (0.0, 0.0), (600.0, 0.0), 5.0, 6.0, approach_length_m=200.0,
                             tau_s=0.05)
    r0, d0 = 450.0, 2.0  # 150 m along: r0/3 = 150 m < L, so the goal approach is already in force
    start = np.array([600.0 - r0, d0])
    chi = ref.desired_course(ref.cross_track(start), r0)
    h = ref.sample(start, 2000, 0.05, course=chi)  # 500 m of path: past the goal
    k = ref.chi_inf * 2.0 / math.pi
    along = h.n
    for r in (300.0, 200.0, 120.0, 60.0):
        i = int(np.argmin(abs((600.0 - along) - r)))
        d = h.e[i]
        expected = d0 * (r / r0) ** (3.0 * k)
        fixed_l = d0 * math.exp(-k * (r0 - r) / ref.length_m)
        assert d == pytest.approx(expected, rel=0.01), (r, d, expected)  # measured 0.02–0.34 %: the 0.25 m Euler steps
        assert abs(d - expected) < 0.5 * abs(fixed_l - expected)  # the fixed-L decay is not what was flown
    i_goal = int(np.argmin(abs(along - 600.0)))  # from r = 60 m on L = 20 m: exp(−k·60/20) of d(60) is left
    # measured 1.2 % low: the Euler error grows as L shrinks (steps are 1/80 of L = 20 m)
    assert abs(h.e[i_goal]) == pytest.approx(d0 * (60.0 / r0) ** (3.0 * k) * math.exp(-k * 3.0), rel=0.05)

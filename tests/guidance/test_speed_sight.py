"""Speed vs sight (issue 13 item 4): SpeedAdaptation's optional sight cap v ≤ d_seen / (Δh / w_c + τ)."""

import math

import numpy as np
import pytest

from noe.errors import ConfigError
from noe.guidance.reference import RouteLineReference
from noe.guidance.speed import SightLimit, SpeedAdaptation, SpeedLimits
from noe.terrain.fused import FusedElevationMap
from noe.terrain.synthetic import Flat
from noe.terrain.truth import LocalGrid

BOUNDS = (-2000.0, 6000.0, -2000.0, 2000.0)


def horizon(terrain, speed, n_steps=200, dt=0.05):
    ref = RouteLineReference(terrain, (0.0, 0.0), (5000.0, 0.0), speed, 6.0)
    return ref.sample((0.0, 0.0), n_steps, dt, course=0.0)


def seen_up_to(d_m):
    return lambda n, e: np.asarray(n) < d_m


def test_the_cap_is_the_closed_form_and_the_profile_settles_on_it():
    terrain = Flat(0.0, bounds=BOUNDS)
    V, d, margin, w, tau = 20.0, 60.0, 38.0, 10.0, 0.45
    sight = SightLimit(seen_up_to(d), margin, tau)
    sp = SpeedAdaptation(terrain, V, SpeedLimits(climb_mps=w), sight=sight)
    h = horizon(terrain, V)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(h.n), np.diff(h.e)))])
    d_seen = sight.seen_distance_m(s, h.n, h.e)
    assert d_seen == pytest.approx(d, abs=V * 0.05 + 1e-9)  # the first sample past d (samples V·dt apart)
    cap = d_seen / (margin / w + tau)
    assert sight.speed_cap_mps(d_seen, w) == pytest.approx(cap, rel=1e-12)
    # Commanded at the cap already: the whole profile is the cap.
    sp.commanded = cap
    _, v = sp.profile(h, h.h)
    np.testing.assert_allclose(v, cap, rtol=1e-12)
    # From the nominal speed: the profile slows at the deceleration limit, v² = V² − 2 a s, to the cap.
    sp.reset()
    s, v = sp.profile(h, h.h)
    expect = np.maximum(np.sqrt(np.maximum(V ** 2 - 2 * 1.5 * s, 0.0)), cap)
    np.testing.assert_allclose(v, expect, rtol=1e-9)
    assert sp.sight_limited_updates == 1  # counted since the reset
    assert sp.adapt(h, h, 0.05, 0.5) is not None


def test_everything_seen_far_enough_leaves_the_reference_untouched():
    terrain = Flat(0.0, bounds=BOUNDS)
    sight = SightLimit(seen_up_to(1e9), 10.0, 0.45)  # path ~200 m seen → cap 200/1.45 ≫ 10 m/s
    sp = SpeedAdaptation(terrain, 10.0, SpeedLimits(), sight=sight)
    h = horizon(terrain, 10.0)
    assert sp.adapt(h, h, 0.05, 0.5) is None
    assert sp.sight_limited_updates == 0
    # No sight given: today's behaviour.
    assert SpeedAdaptation(terrain, 10.0).sight is None


def test_sight_from_a_fused_map_counts_only_cells_seen_at_all_four_corners():
    grid = LocalGrid(0.0, -50.0, 10.0, (40, 11))
    fused = FusedElevationMap(Flat(0.0, bounds=(0, 390, -50, 50)), grid, 19.0)
    fused.count[:8, :] = 1  # nodes n = 0 … 70 m seen
    sight = SightLimit.from_fused(fused, 38.0)
    s = np.linspace(0.0, 300.0, 301)
    assert sight.seen_distance_m(s, s, np.zeros_like(s)) == 70.0  # the cell [70, 80) m has its n = 80 corners unseen
    # One unseen corner is enough: the node (30 m, 0 m) unseen ends the seen distance at its cells' edge, 20 m.
    fused.count[:8, :] = 1
    fused.count[3, 5] = 0
    assert sight.seen_distance_m(s, s, np.zeros_like(s)) == 20.0
    assert bool(fused.seen_at(25.0, 9.9)) is False and bool(fused.seen_at(25.0, 10.0)) is True  # cells e ≥ 10 m
    fused.count[...] = 1
    assert sight.seen_distance_m(s, s, np.zeros_like(s)) == 300.0


def test_the_unscanned_node_behind_the_start_does_not_end_the_seen_distance():
    """At t = 0 the cell under the vehicle can have a corner behind it (n = 0 for a vehicle at n = 4 m on a
    10 m grid) that the forward LIDAR has not reached: the samples there are within a node's diagonal
    (14.1 m) and come before the first seen one, so they do not make d = 0."""
    grid = LocalGrid(0.0, -50.0, 10.0, (40, 11))
    fused = FusedElevationMap(Flat(0.0, bounds=(0, 390, -50, 50)), grid, 19.0)
    fused.count[1:8, :] = 1  # n = 10 … 70 m seen, the node at n = 0 not
    sight = SightLimit.from_fused(fused, 38.0)
    assert sight.near_m == pytest.approx(10.0 * math.sqrt(2.0))
    s = np.linspace(0.0, 300.0, 301)
    start = 4.0  # the vehicle at n = 4 m: its samples n < 10 m lie in the cell with the unseen n = 0 corners
    assert sight.seen_distance_m(s, start + s, np.zeros_like(s)) == 66.0  # cells seen from n = 10 to 70 m
    # An unseen stretch reaching past near_m ends the seen distance at its first sample past near_m …
    fused.count[:, :] = 0
    fused.count[2:8, :] = 1  # nodes n = 0 and 10 m unseen: the cells up to n = 20 m (s = 16 m)
    assert sight.seen_distance_m(s, start + s, np.zeros_like(s)) == 15.0  # the first sample at s ≥ 14.1 m
    # … and so does an unseen node after a seen one, however near (the stretch is not leading).
    fused.count[:, :] = 1
    fused.count[2, :] = 0  # n = 20 m unseen: the cells from n = 10 m
    assert sight.seen_distance_m(s, 4.0 + s, np.zeros_like(s)) == 6.0


def test_bad_sight_settings_are_refused():
    for bad in (-1.0, math.nan):
        with pytest.raises(ConfigError, match="climb_margin_m"):
            SightLimit(seen_up_to(10.0), bad)


def test_the_envelope_is_the_lowest_profile_above_with_the_pull_up_bounded():
    sight = SightLimit(seen_up_to(1e9), 38.0)  # defaults: pull-up bounded, push-over not
    assert sight.push_mps2 is None and sight.pull_mps2 == 1.5
    dt, a = 0.05, sight.pull_mps2
    t = np.arange(201) * dt
    # A line and a gentle valley (curvature below the bound) are left as they are.
    for h in (100.0 - 3.0 * t, 100.0 - 3.0 * t + 0.5 * 1.0 * (t - 5.0) ** 2):
        np.testing.assert_allclose(sight.envelope(h, dt), h, atol=1e-9)
    # A 10 m step at 5 s: the profile rises ahead of it, never below it, with h'' ≤ a (discrete).
    h = np.where(t < 5.0, 100.0, 110.0)
    env = sight.envelope(h, dt)
    assert np.all(env >= h - 1e-12)
    assert np.max(np.diff(env, 2)) <= a * dt * dt * (1 + 1e-9)
    np.testing.assert_allclose(env[t >= 5.0], 110.0)
    # The smallest such profile: the level, then a parabola of curvature a leaving it tangentially at
    # t₁ = 5 − √(2·10/a) and meeting the step's top at 5 s.
    t1 = 5.0 - math.sqrt(2.0 * 10.0 / a)
    expect = np.where(t < 5.0, 100.0 + 0.5 * a * np.maximum(t - t1, 0.0) ** 2, 110.0)
    np.testing.assert_allclose(env, expect, atol=1e-5)  # the hull's vertices are samples (measured 1.7e-6 m)
    # A sharp V valley is bridged; its rims stay.
    h = 100.0 + 4.0 * np.abs(t - 5.0)
    env = sight.envelope(h, dt)
    assert env[100] > h[100] + 1.0 and env[0] == pytest.approx(h[0]) and env[-1] == pytest.approx(h[-1])
    # Both bounds off: unchanged; a push-over bound: D'' ≥ −push (a crest is rounded from above).
    np.testing.assert_array_equal(SightLimit(seen_up_to(1e9), 38.0, pull_mps2=None).envelope(h, dt), h)
    crest = 100.0 - 4.0 * np.abs(t - 5.0)
    env = SightLimit(seen_up_to(1e9), 38.0, push_mps2=2.0, pull_mps2=None).envelope(crest, dt)
    assert np.all(env >= crest - 1e-12) and np.min(np.diff(env, 2)) >= -2.0 * dt * dt * (1 + 1e-9)
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ConfigError, match="pull_mps2"):
            SightLimit(seen_up_to(10.0), 38.0, pull_mps2=bad)


def test_at_nominal_speed_only_a_sight_limited_adaptation_raises_the_reference():
    from noe.terrain.synthetic import SineHills

    terrain = SineHills([(5.0, 100.0)], 100.0, bounds=BOUNDS)  # at 10 m/s: h'' up to 1.97 m/s² > 1.5
    h = horizon(terrain, 10.0)
    assert SpeedAdaptation(terrain, 10.0).adapt(h, h, 0.05, 0.5) is None  # without a sight: today's
    sp = SpeedAdaptation(terrain, 10.0, SpeedLimits(), sight=SightLimit(seen_up_to(1e9), 10.0))
    out = sp.adapt(h, h, 0.05, 0.5)
    assert out is not None and sp.enveloped_updates == 1 and sp.sight_limited_updates == 0
    np.testing.assert_array_equal(out.n, h.n)  # not re-timed: only the altitude
    assert np.all(out.h >= h.h - 1e-12) and out.h.max() - h.h.max() < 1e-9  # valleys bridged, crests kept
    assert np.max(np.diff(out.h, 2)) <= 1.5 * 0.05 ** 2 * (1 + 1e-9) < np.max(np.diff(h.h, 2))


def test_unseen_terrain_is_held_on_the_seen_trend_never_below_it():
    """Past the seen distance the altitude reference is at least h_last + slope·(s − s_last), the slope that of
    the last TREND_M of seen path (closed form on a 0.5 ramp seen up to 40 m, a map that dives after it)."""
    from noe.guidance.speed import TREND_M

    s = np.arange(0.0, 101.0, 1.0)
    n, e = s.copy(), np.zeros_like(s)
    ramp = 6.0 + 0.5 * s
    dive = np.where(s < 40.0, ramp, ramp[40] - 1.0 * (s - 40.0))  # the unseen map falls away at 1:1
    sight = SightLimit(seen_up_to(40.0), 38.0)  # samples n < 40 m seen: the first unseen one is s = 40 m
    held = sight.hold_seen_trend(s, n, e, dive)
    np.testing.assert_array_equal(held[:40], dive[:40])  # the seen part is not touched
    last = 39
    back = int(np.searchsorted(s, s[last] - TREND_M))
    slope = (dive[last] - dive[back]) / (s[last] - s[back])
    assert slope == pytest.approx(0.5)
    trend = dive[last] + 0.5 * (s[40:] - s[last])
    np.testing.assert_allclose(held[40:], np.minimum(trend, dive[40:] + 38.0), rtol=1e-12)  # capped 38 m above
    assert np.any(held[40:] == trend) and np.any(held[40:] < trend)  # the trend and the cap each bind somewhere
    # A map above the trend stands (the hold only raises); a fully seen path is returned as given.
    wall = np.where(s < 40.0, ramp, ramp + 30.0)
    np.testing.assert_array_equal(sight.hold_seen_trend(s, n, e, wall), wall)
    np.testing.assert_array_equal(SightLimit(seen_up_to(1e9), 38.0).hold_seen_trend(s, n, e, dive), dive)
    # … also when its last sample breaks the slope (the seen distance is then s[-1] as for an unseen last
    # sample: the hold must tell the two apart), and when the path's end repeats its last point.
    crest = np.where(s < 100.0, ramp, ramp[99])
    np.testing.assert_array_equal(SightLimit(seen_up_to(1e9), 38.0).hold_seen_trend(s, n, e, crest), crest)
    s_rep = np.concatenate([s, [100.0, 100.0]])
    h_rep = np.concatenate([crest, [crest[-1]] * 2])
    np.testing.assert_array_equal(SightLimit(seen_up_to(1e9), 38.0).hold_seen_trend(s_rep, s_rep, s_rep * 0, h_rep),
                                  h_rep)
    # The hold is capped at climb_margin_m above the map: a steep seen climb is not carried on without bound.
    low = SightLimit(seen_up_to(40.0), 10.0).hold_seen_trend(s, n, e, dive)
    np.testing.assert_allclose(low[40:], np.minimum(dive[last] + 0.5 * (s[40:] - s[last]), dive[40:] + 10.0))
    assert np.max(low[40:] - dive[40:]) == pytest.approx(10.0)
    # Nothing seen (or one sample): no trend to hold.
    np.testing.assert_array_equal(SightLimit(seen_up_to(-1.0), 38.0).hold_seen_trend(s, n, e, dive), dive)

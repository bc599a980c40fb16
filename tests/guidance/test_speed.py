"""Speed adaptation (noe.guidance.speed): the profile against its closed form, the re-timing, and the
flights it exists for (a steep slope seen ahead at 45 kts)."""

import math

import numpy as np
import pytest

from noe.control import MPCConfig
from noe.errors import ConfigError
from noe.guidance.reference import RouteLineReference
from noe.guidance.speed import SpeedAdaptation, SpeedLimits
from noe.sim import Route, run_closed_loop
from noe.sim.closed_loop import initial_state
from noe.terrain.synthetic import Flat, Ramp
from noe.vehicle import HelicopterParams, velocity_ned

KTS = 0.514444
BOUNDS = (-2000.0, 6000.0, -2000.0, 2000.0)


def horizon(terrain, speed, n_steps=200, dt=0.05):
    ref = RouteLineReference(terrain, (0.0, 0.0), (5000.0, 0.0), speed, 6.0)
    return ref.sample((0.0, 0.0), n_steps, dt, course=0.0)


def test_level_ground_keeps_the_reference_untouched():
    terrain = Flat(0.0, bounds=BOUNDS)
    sp = SpeedAdaptation(terrain, 20.0)
    h = horizon(terrain, 20.0)
    assert sp.adapt(h, h, 0.05, 0.5) is None
    assert sp.commanded == 20.0 and sp.adapted_updates == 0


def test_profile_is_the_slope_limit_reached_by_constant_deceleration():
    slope = math.radians(50.0)
    V, level = 23.15, 200.0  # the slowdown to the slope's limit needs 155 m: it fits
    terrain = Ramp(slope, 0.0, 0.0, level_m=level, bounds=BOUNDS)
    lim = SpeedLimits(climb_mps=10.0, descent_mps=8.0, decel_mps2=1.5, accel_mps2=1.0)
    sp = SpeedAdaptation(terrain, V, lim)
    h = horizon(terrain, V)
    s, v = sp.profile(h, h.h)
    v_slope = 10.0 / math.tan(slope)  # 8.39 m/s on the slope
    on = s > level + 1.0
    np.testing.assert_allclose(v[on], v_slope, rtol=1e-9)
    # ahead of the kink: v(s) = sqrt(v_slope² + 2 a (s_kink − s)), capped at V; the kink lies inside one
    # segment (samples V·dt = 1.16 m apart) whose slope is partial, so the parabola starts at the first
    # sample wholly on the slope: at most two samples past the kink
    ds = s[1] - s[0]
    lo = np.minimum(V, np.sqrt(v_slope**2 + 2 * 1.5 * np.maximum(level - s, 0.0)))
    hi = np.minimum(V, np.sqrt(v_slope**2 + 2 * 1.5 * np.maximum(level + 2 * ds - s, 0.0)))
    before = s < level
    assert np.all(v[before] >= lo[before] - 1e-9) and np.all(v[before] <= hi[before] + 1e-9)
    assert np.sum(v[before] < V - 1e-9) > 50  # the slowdown starts well ahead of the kink


def test_a_limit_seen_too_late_is_approached_at_the_deceleration_limit_not_by_a_step():
    """Started at 45 kts on a 50° slope: the profile falls from the commanded speed at exactly 1.5 m/s²
    (v² = V² − 2 a s) until it meets the slope's limit, then holds it."""
    slope, V = math.radians(50.0), 23.15
    terrain = Ramp(slope, 0.0, 0.0, level_m=-100.0, bounds=BOUNDS)  # on the slope from the start
    sp = SpeedAdaptation(terrain, V)
    h = horizon(terrain, V)
    s, v = sp.profile(h, h.h)
    v_slope = 10.0 / math.tan(slope)
    falling = np.sqrt(np.maximum(V**2 - 2 * 1.5 * s, 0.0))
    np.testing.assert_allclose(v, np.maximum(falling, v_slope), rtol=1e-9, atol=1e-9)


def test_retimed_reference_advances_at_the_profile_speed():
    slope = math.radians(50.0)
    V = 23.15
    terrain = Ramp(slope, 0.0, 0.0, level_m=200.0, bounds=BOUNDS)  # 155 m of deceleration fit
    sp = SpeedAdaptation(terrain, V)
    h = horizon(terrain, V, n_steps=400)  # 20 s: the deceleration (9.8 s) and some of the slope
    out = sp.adapt(h, h, 0.05, 0.5)
    assert out is not None
    step = np.hypot(np.diff(out.n), np.diff(out.e)) / 0.05  # m/s between samples
    s, v = sp.profile(h, h.h)
    assert step[0] == pytest.approx(V, rel=0.02)  # starts at the commanded (nominal) speed
    assert step[-1] == pytest.approx(10.0 / math.tan(slope), rel=0.01)  # ends on the slope at the limit
    assert np.all(np.diff(step) <= 1e-6)  # decelerating only
    np.testing.assert_allclose(out.h - out.terrain, 6.0, atol=1e-9)  # still 6 m over the terrain at the new points
    # the slowdown starts (200 − 155) m ahead, ~2 s from now: after one update period still nominal
    assert sp.commanded == pytest.approx(V)
    out = sp.adapt(h, h, 0.05, 4.0)  # 4 s on: 2 s into the deceleration at 1.5 m/s²
    assert V - 1.5 * 2.0 - 0.5 < sp.commanded < V - 1.5 * 2.0 + 0.5


def test_bad_limits_are_refused():
    with pytest.raises(ConfigError, match="climb_mps"):
        SpeedLimits(climb_mps=0.0)
    with pytest.raises(ConfigError, match="nominal speed"):
        SpeedAdaptation(Flat(0.0), -1.0)


@pytest.mark.parametrize("slope_deg", [60.0, -60.0])
def test_steep_slope_ahead_at_45_kts_is_flown_slower(slope_deg):
    """300 m of level ground, then a ±60° slope, at 45 kts (23.2 m/s): the vehicle slows to the climb or
    descent limit (10 / 8 m/s vertical) before the kink and keeps ≥ 4 m of its 6 m clearance.  Without the
    adaptation (measured: the issue's grid) the climb ends 2.0 m above ground with a 9.1 m AGL error and
    the descent diverges."""
    terrain = Ramp(math.radians(slope_deg), 0.0, 0.0, level_m=300.0, bounds=BOUNDS)
    V = 45 * KTS
    route = Route((0.0, 0.0), (300.0 + 40 * V, 0.0), V)
    sp = SpeedAdaptation(terrain, V)
    r = run_closed_loop(terrain, route, MPCConfig(), supervise=True, speed=sp)
    assert r.status.ok, r.message
    assert r.summary["min_clearance_m"] > 4.0
    limit = (10.0 if slope_deg > 0 else 8.0) / math.tan(math.radians(abs(slope_deg)))
    assert r.summary["speed_adaptation"]["min_speed_mps"] == pytest.approx(limit, rel=0.02)
    on_slope = r.x[:, 9] > 400.0
    ground_speed = np.hypot(*np.diff(r.x[:, 9:11], axis=0).T) / np.diff(r.t)
    assert np.median(ground_speed[on_slope[1:]]) == pytest.approx(limit, rel=0.1)


def test_a_lagging_vehicle_is_asked_to_speed_up_no_harder_than_a_restore():
    """Nominal 34 kts, the vehicle at 5 m/s along the path: the re-timed reference covers s(t) = v₀t + ½a_a t²
    (a_a = accel_mps2 = 1 m/s², the restore's rate; it reaches 17.5 m/s only after 12.5 s, past the 10 s
    horizon), while the commanded speed stays nominal — the vehicle lags, the target does not."""
    terrain = Flat(0.0, bounds=BOUNDS)
    V, v0 = 34 * KTS, 5.0
    sp = SpeedAdaptation(terrain, V)
    h = horizon(terrain, V)
    out = sp.adapt(h, h, 0.05, 0.5, vehicle_mps=v0)
    assert out is not None
    t = np.arange(len(out.n)) * 0.05
    # tolerance: the re-timed positions are linear in time between the path's samples (V·dt = 0.87 m apart,
    # reached 0.17 s apart at 5 m/s), whose chord misses the parabola by at most a·Δt²/8 = 3.7e-3 m
    ds = V * 0.05
    np.testing.assert_allclose(np.hypot(out.n, out.e), v0 * t + 0.5 * 1.0 * t**2, atol=1.0 * (ds / v0) ** 2 / 8)
    assert sp.commanded == V


@pytest.mark.parametrize("extra_mps", [0.0, 3.0])
def test_a_vehicle_at_or_above_the_profile_speed_meets_no_cap(extra_mps):
    terrain = Flat(0.0, bounds=BOUNDS)
    sp = SpeedAdaptation(terrain, 20.0)
    h = horizon(terrain, 20.0)
    assert sp.adapt(h, h, 0.05, 0.5, vehicle_mps=20.0 + extra_mps) is None  # the nominal timing, bit for bit


def test_a_slow_start_under_a_fast_nominal_speed_is_flown_as_a_restore():
    """Started trimmed at 5 m/s with a nominal 34 kts (17.5 m/s) over flat ground: the vehicle speeds up at about
    the restore's 1 m/s² (trimmed, that is a pitch of atan(1/g) ≈ 6° more nose-down) and keeps its height.
    Measured: 8.7° at most, height within 0.018 m, 13.0 m/s at 8 s; without the cap (the reference starting
    at 17.5 m/s, 12 m ahead of the vehicle after 1 s) it pitched 50° nose down, height within 0.28 m."""
    from noe.vehicle import HelicopterParams, State, trim_forward

    terrain = Flat(0.0, bounds=BOUNDS)
    V = 34 * KTS
    route = Route((0.0, 0.0), (600.0, 0.0), V)
    params = HelicopterParams()
    x0 = np.array(trim_forward(5.0, 0.0, params)[0], dtype=float)
    x0[State.D] = -6.0
    r = run_closed_loop(terrain, route, MPCConfig(), params, x0=x0, supervise=True,
                        speed=SpeedAdaptation(terrain, V), time_limit_s=12.0)
    assert r.status.value in ("reached_goal", "time_limit"), r.message
    first = r.t <= 10.0
    assert np.max(np.abs(np.degrees(r.x[first, State.THETA]))) < 15.0
    assert np.max(np.abs(-r.x[first, State.D] - 6.0)) < 0.1
    ground_speed = np.hypot(*np.diff(r.x[:, 9:11], axis=0).T) / np.diff(r.t)
    assert ground_speed[int(8.0 / 0.05)] == pytest.approx(5.0 + 1.0 * 8.0, abs=2.0)


def _time_to_cover(distance_m, v0, cap, decel, accel, dt=1e-4):
    """Time (s) a point starting at v0 that slows at ``decel`` (or speeds up at ``accel``) to ``cap`` and holds it
    takes to cover ``distance_m``: explicit time stepping, independent of the closed form under test."""
    t, s, v = 0.0, 0.0, v0
    while s < distance_m:
        a = -decel if v > cap else (accel if v < cap else 0.0)
        v_next = max(v + a * dt, cap) if a < 0 else (min(v + a * dt, cap) if a > 0 else v)
        s += 0.5 * (v + v_next) * dt
        v, t = v_next, t + dt
    return t


@pytest.mark.parametrize("not_before_s, expected_cap", [(8.5, None), (5.0, math.inf), (10.0, 3.0)])
def test_arrival_cap_is_the_speed_that_takes_the_time(not_before_s, expected_cap):
    """From 20 m/s, 120 m ahead, decel 1.5 m/s²: at the nominal speed it takes 6 s (5 s: no cap).  8.5 s needs a
    cap c with (20 − c)/1.5 + (120 − (400 − c²)/3)/c = 8.5 (c ≈ 11 m/s); the motion integrated step by step
    under c takes 8.5 s.  10 s is beyond any cap: slowing at 1.5 m/s² over all 120 m takes 9.12 s at best, so
    the cap is the speed floor (3 m/s)."""
    terrain = Flat(0.0, bounds=BOUNDS)
    sp = SpeedAdaptation(terrain, 20.0, SpeedLimits(decel_mps2=1.5, accel_mps2=1.0, min_speed_mps=3.0))
    cap = sp.arrival_cap_mps(120.0, not_before_s)
    if expected_cap is not None:
        assert cap == expected_cap
        return
    assert 10.0 < cap < 12.0
    assert _time_to_cover(120.0, 20.0, cap, 1.5, 1.0) == pytest.approx(not_before_s, abs=1e-3)


def test_a_sample_not_to_be_reached_sooner_is_reached_no_sooner():
    """A wire zone at sample 120 (120 m at 20 m/s, 0.05 s samples) not to be reached before 8.5 s: the profile
    there arrives no sooner (its own trapezoidal arrival times, within their second-order error); with 5 s the
    profile is the nominal one, bit for bit."""
    from noe.guidance.speed import _arrival_times

    terrain = Flat(0.0, bounds=BOUNDS)
    sp = SpeedAdaptation(terrain, 20.0)
    h = horizon(terrain, 20.0)
    s, v = sp.profile(h, h.h, [(120, 5.0)])
    assert np.all(v == 20.0)
    s, v = sp.profile(h, h.h, [(120, 8.5)])
    assert _arrival_times(s, v)[120] >= 8.5 * (1 - 1e-3)
    assert np.all(np.diff(v[:121]) <= 1e-12)  # only slowing on the way there, at ≤ decel_mps2
    assert sp.adapt(h, h, 0.05, 0.5, not_before=[(120, 8.5)]) is not None


def test_entry_speed_is_the_slope_limit_reached_by_the_backward_pass():
    """On a slope from the start the entry is the climb (descent) limit w / tan γ, reached over the first sample's
    segment (sample 0 carries no slope of its own): √(v_lim² + 2 a_d ds₀); 100 m before a slope the backward
    pass from it, capped at V; on level ground the nominal speed."""
    V = 45 * KTS
    for deg, rate in ((31.0, 10.0), (-31.0, 8.0)):
        terrain = Ramp(math.radians(deg), 0.0, 0.0, level_m=-100.0, bounds=BOUNDS)
        h = horizon(terrain, V)
        ds0 = math.hypot(h.n[1] - h.n[0], h.e[1] - h.e[0])
        v_lim = rate / math.tan(math.radians(abs(deg)))
        assert SpeedAdaptation(terrain, V).entry_speed_mps(h) == pytest.approx(
            math.sqrt(v_lim**2 + 2 * 1.5 * ds0), rel=1e-12)
    terrain = Ramp(math.radians(50.0), 0.0, 0.0, level_m=100.0, bounds=BOUNDS)
    h = horizon(terrain, V)
    v_lim = 10.0 / math.tan(math.radians(50.0))
    entry = SpeedAdaptation(terrain, V).entry_speed_mps(h)  # the kink lies inside a segment: up to 2 samples late
    late = 2 * V * 0.05
    assert math.sqrt(v_lim**2 + 2 * 1.5 * 100.0) - 1e-9 <= entry <= math.sqrt(v_lim**2 + 2 * 1.5 * (100.0 + late))
    flat = Flat(0.0, bounds=BOUNDS)
    assert SpeedAdaptation(flat, V).entry_speed_mps(horizon(flat, V)) == V


@pytest.mark.parametrize("slope_deg, clearance_old, clearance_new", [(40.0, -0.53, 3.59), (31.0, 1.80, 3.60)])
def test_a_level_entry_onto_a_slope_starts_at_the_entry_speed(slope_deg, clearance_old, clearance_new):
    """45 kts level onto a 31° / 40° slope from the start: entered at the nominal speed the climb rate must step
    by V·tan γ = 14 / 19 m/s, beyond the 13 m/s at which the entry error reaches the 6 m AGL (measured: 1.80 m
    least clearance on 31°, a collision on 40°); entered at the entry speed (the slope's climb limit) the step is
    10 m/s and 3.6 m of clearance stay (the figures of the flights as run, ±0.2 m)."""
    terrain = Ramp(math.radians(slope_deg), 0.0, 0.0, level_m=-100.0, bounds=BOUNDS)
    V = 45 * KTS
    route = Route((0.0, 0.0), (300.0, 0.0), V)
    new = run_closed_loop(terrain, route, MPCConfig(), supervise=True, speed=SpeedAdaptation(terrain, V))
    entry = new.summary["speed_adaptation"]["entry_speed_mps"]
    assert entry < 10.0 / math.tan(math.radians(slope_deg)) + 0.2
    v0 = velocity_ned(new.x[0])
    assert math.hypot(v0[0], v0[1]) == pytest.approx(entry, rel=1e-9) and abs(v0[2]) < 1e-9  # level, at that speed
    assert new.status.ok and new.summary["min_clearance_m"] == pytest.approx(clearance_new, abs=0.2)
    x0, _ = initial_state(terrain, route, HelicopterParams())  # the nominal-speed entry, as before
    old = run_closed_loop(terrain, route, MPCConfig(), supervise=True, speed=SpeedAdaptation(terrain, V), x0=x0)
    assert old.summary["min_clearance_m"] == pytest.approx(clearance_old, abs=0.2)
    assert new.summary["min_clearance_m"] > old.summary["min_clearance_m"] + 1.5


def test_a_level_entry_behind_a_rate_limited_rotor_is_slowed_to_its_loss_limit():
    """EntryActuator on a 30° plane from the start, a pure thrust rate limit r (no lag, no delay): entering level at
    v the climb bound is (2/3)·√(2/r)·(v tanγ)^1.5 (tests/studies: the closed form of entry_bound_m), so the
    largest speed with a loss of L is v = (1.5 L √(r/2))^(2/3) / tanγ — 10.1 m/s for L = 3 m, r = 2 g/s, below the
    slope's climb limit (17.4 m/s).  On the path, or without the actuator, the climb limit alone."""
    from noe.guidance.speed import EntryActuator

    g, gam, V = 9.80665, math.radians(30.0), 45 * KTS
    terrain = Ramp(gam, 0.0, 0.0, level_m=-100.0, bounds=BOUNDS)
    act = EntryActuator(thrust0=g, thrust_max=3.5 * g, tau_s=0.0, rate=2 * g, delay_s=0.0, loss_max_m=3.0)
    sp = SpeedAdaptation(terrain, V, entry_actuator=act)
    h = horizon(terrain, V)
    expect = (1.5 * 3.0 * math.sqrt(2 * g / 2)) ** (2 / 3) / math.tan(gam)
    entry = sp.entry_speed_mps(h, level=True)
    assert entry == pytest.approx(expect, rel=2e-3)
    assert act.loss_m(terrain, (0.0, 0.0), 0.0, entry) <= 3.0 < act.loss_m(terrain, (0.0, 0.0), 0.0, entry * 1.01)
    climb_limit = SpeedAdaptation(terrain, V).entry_speed_mps(h)
    assert sp.entry_speed_mps(h, level=False) == climb_limit > 17.0

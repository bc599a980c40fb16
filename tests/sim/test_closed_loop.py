"""Closed loop: every way a run can end is a named status with its time and place."""

from __future__ import annotations

import math

import numpy as np
import pytest

from noe.control import MPCConfig
from noe.errors import ConfigError
from noe.sim import HelicopterPlant, Route, RunResult, RunStatus, initial_state, run_closed_loop
from noe.sim.closed_loop import min_clearance_between
from noe.terrain import Flat, GaussianMountain, Ramp
from noe.vehicle import Control, HelicopterParams, State

PARAMS = HelicopterParams()
SHORT = Route(start_ne=(0.0, 0.0), goal_ne=(300.0, 0.0), speed_mps=10.0)


class ThrustCutPlant(HelicopterPlant):
    """Main-rotor thrust drops to zero after ``t_cut`` s: the vehicle must hit the ground."""

    def __init__(self, params, dt, t_cut):
        super().__init__(params, dt)
        self.t_cut, self.t = t_cut, 0.0

    def step(self, x, u):
        self.t += self.dt
        if self.t > self.t_cut:
            u = np.array(u, dtype=float)
            u[Control.T_MR] = 0.0
        return super().step(x, u)


class ReversedCyclicPlant(HelicopterPlant):
    """Cyclic wired backwards: the controller's model is wrong in sign, so the loop diverges."""

    def step(self, x, u):
        u = np.array(u, dtype=float)
        u[[Control.THETA_R, Control.THETA_P]] *= -1.0
        return super().step(x, u)


def test_reaches_goal_inside_the_capture_radius():
    result = run_closed_loop(Flat(50.0), SHORT)
    assert result.status is RunStatus.REACHED_GOAL
    end = result.x[-1, [State.N, State.E]]
    assert np.hypot(*(end - SHORT.goal_ne)) <= SHORT.capture_radius_m
    # one step earlier it was still outside: the run ends on first entry
    prev = result.x[-2, [State.N, State.E]]
    assert np.hypot(*(prev - SHORT.goal_ne)) > SHORT.capture_radius_m
    assert result.summary["sim_time_s"] == pytest.approx((300.0 - 10.0) / 10.0, abs=0.1)


def test_thrust_cut_ends_in_ground_collision_with_time_and_place():
    """Thrust cut just after an update, next update 2 s later: the fall from 6 m lands first."""
    plant = ThrustCutPlant(PARAMS, 0.05, t_cut=2.05)
    cfg = MPCConfig(update_steps=40)  # updates at t = 0, 2, 4 s
    result = run_closed_loop(Flat(50.0), SHORT, cfg, plant=plant)
    assert result.status is RunStatus.GROUND_COLLISION
    assert "t = " in result.message and "n = " in result.message
    # the place named is where the flight ended (the location text is formatted lazily, after the step)
    named_n = float(result.message.split("n = ")[1].split(" m")[0])
    assert named_n == pytest.approx(result.x[-1, State.N], abs=0.05)
    # free fall from 6 m: sqrt(2·6/g) ≈ 1.11 s after the cut (level attitude, drag on w negligible)
    assert result.t[-1] == pytest.approx(2.05 + math.sqrt(2 * 6.0 / PARAMS.g), abs=0.1)
    assert result.summary["min_clearance_m"] < 0.0


def test_clearance_is_checked_between_samples():
    """A 2 m-wide pinnacle between two samples 1 m apart: both ends clear, the chord is not."""
    bump = GaussianMountain(peak_m=10.0, sigma_m=0.15, center_ne=(0.5, 0.0), base_m=0.0)
    x0 = np.zeros(12)
    x1 = np.zeros(12)
    x0[State.D] = x1[State.D] = -6.0
    x1[State.N] = 1.0
    assert bump.elevation(0.0, 0.0) < 0.1 and bump.elevation(1.0, 0.0) < 0.1
    clearance, _ = min_clearance_between(bump, x0, x1, n_points=9)
    assert clearance < -3.0


def test_wrong_plant_diverges_without_a_traceback():
    """Knocked into a roll rate, a plant with reversed cyclic rolls over: a named end, not a crash.
    (Either the attitude passes 80°, or the MPC's 10 s nominal rollout of the tumbling state
    flies off the 200 km terrain, or the QP about that tumbling nominal is refused as unhealthy
    (noe.control.supervisor.qp_health) first; supervised, only the physical end remains.)"""
    x0, _ = initial_state(Flat(50.0), SHORT, PARAMS)
    x0[State.P] = 0.3
    result = run_closed_loop(Flat(50.0), SHORT, plant=ReversedCyclicPlant(PARAMS, 0.05), x0=x0)
    assert (result.status in (RunStatus.DIVERGED, RunStatus.LEFT_TERRAIN)
            or (result.status is RunStatus.SOLVER_FAILURE and "unhealthy QP" in result.message))
    assert result.t[-1] < 10.0 and "t = " in result.message
    assert np.all(np.isfinite(result.u))  # never NaN controls in the record
    supervised = run_closed_loop(Flat(50.0), SHORT, plant=ReversedCyclicPlant(PARAMS, 0.05), x0=x0, supervise=True)
    assert supervised.status is RunStatus.DIVERGED and np.all(np.isfinite(supervised.u))


def test_a_wall_too_steep_to_climb_is_infeasible_with_time_and_place():
    """A 60° ramp at 30 m/s cannot be followed with a hard floor: the thesis' abort, named."""
    wall = Ramp(math.radians(60.0), uphill_heading_rad=0.0, height_m=0.0, bounds=(-5000, 5000, -5000, 5000))
    start_ground = wall.elevation(-400.0, 0.0)
    assert start_ground < 0
    route = Route(start_ne=(-400.0, 0.0), goal_ne=(400.0, 0.0), speed_mps=30.0)
    result = run_closed_loop(wall, route)
    assert result.status is RunStatus.INFEASIBLE
    assert "t = " in result.message and "n = " in result.message
    assert np.all(np.isfinite(result.u))


def test_time_limit():
    result = run_closed_loop(Flat(0.0), SHORT, time_limit_s=5.0)
    assert result.status is RunStatus.TIME_LIMIT
    assert result.t[-1] == pytest.approx(5.0)


def test_leaving_the_terrain_is_named():
    small = Flat(0.0, bounds=(-100.0, 250.0, -100.0, 100.0))
    # goal inside the terrain but the MPC's 10 s look-ahead runs off its edge ... the reference clamps,
    # yet a lateral start offset sends the nominal across the side edge
    route = Route(start_ne=(0.0, 0.0), goal_ne=(240.0, 0.0), speed_mps=10.0)
    x0, _ = initial_state(small, route, PARAMS)
    x0[State.V] = 25.0  # a strong sideways velocity carries the prediction over e = 100 m
    result = run_closed_loop(small, route, x0=x0)
    assert result.status is RunStatus.LEFT_TERRAIN
    # the vehicle itself is still over the terrain: the message says whose path left it
    assert small.contains(result.x[-1, State.N], result.x[-1, State.E])
    assert "predicted trajectory left the terrain" in result.message


def test_start_outside_terrain_is_bad_input():
    with pytest.raises(ConfigError, match="outside the terrain"):
        run_closed_loop(Flat(0.0, bounds=(100, 200, 100, 200)), SHORT)


def test_route_checks():
    with pytest.raises(ConfigError, match="capture radius"):
        Route(start_ne=(0, 0), goal_ne=(5, 0), speed_mps=10.0)
    with pytest.raises(ConfigError, match="speed"):
        Route(start_ne=(0, 0), goal_ne=(500, 0), speed_mps=-1.0)


def test_result_round_trip(tmp_path):
    result = run_closed_loop(Flat(50.0), SHORT, settings={"label": "rt"})
    result.save(tmp_path / "run")
    loaded = RunResult.load(tmp_path / "run")
    np.testing.assert_allclose(loaded.x, result.x, rtol=1e-8, atol=1e-6)
    np.testing.assert_allclose(loaded.mpc["qp_ms"], result.mpc["qp_ms"], rtol=1e-8)
    assert loaded.status is result.status and loaded.settings == {"label": "rt"}
    assert loaded.summary["agl_error_max_abs_m"] == pytest.approx(result.summary["agl_error_max_abs_m"])
    assert loaded.summary.keys() == result.summary.keys()


# ------------------------------------------------------------------ the entry: level or on the path

def test_on_path_entry_trims_at_the_slope_and_removes_the_level_entry_transient():
    """On a plane descending at 15° along the route the reference's altitude falls at exactly tan 15° per m,
    so the on-path start's flight-path angle is −15° (to round-off) with horizontal speed V, and its trim
    is steady: flying it, the AGL error stays at the trim's and the prediction's round-off.  The level
    start meets the same slope with zero vertical speed: V·tan 15° = 2.68 m/s of descent to build.
    Measured (10 m/s, the first 10 s): max |AGL error| 0.0019 m on the path against 0.46 m level."""
    from noe.guidance.reference import RouteLineReference
    from noe.sim import path_start
    from noe.vehicle.trim import body_to_ned

    slope = math.radians(15.0)
    terrain = Ramp(slope, uphill_heading_rad=math.pi, height_m=500.0)  # falls toward north
    route = Route((0.0, 0.0), (400.0, 0.0), 10.0)
    P = HelicopterParams()
    ref = RouteLineReference(terrain, route.start_ne, route.goal_ne, route.speed_mps, route.agl_m)
    x0, u0 = path_start(terrain, route, P, ref, 0.05)
    v = body_to_ned(x0[State.PHI], x0[State.THETA], x0[State.PSI]) @ x0[[State.U, State.V, State.W]]
    assert v[2] / v[0] == pytest.approx(math.tan(slope), rel=1e-9)  # descending at the slope
    assert math.hypot(v[0], v[1]) == pytest.approx(10.0, rel=1e-9)  # the nominal horizontal speed
    assert -x0[State.D] - terrain.elevation(0.0, 0.0) == pytest.approx(route.agl_m)
    errs = {}
    for entry in ("level", "on_path"):
        r = run_closed_loop(terrain, route, MPCConfig(), P, time_limit_s=10.0, entry=entry)
        errs[entry] = float(np.max(np.abs(r.agl - route.agl_m)))
    assert errs["on_path"] < 0.01 and errs["level"] > 0.3
    with pytest.raises(ConfigError, match="entry must be one of"):
        run_closed_loop(terrain, route, MPCConfig(), P, entry="dive")

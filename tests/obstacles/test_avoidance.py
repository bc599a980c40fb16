"""Sensing range, constraint rows, and flights over a wire / around a tree on synthetic terrain."""

from __future__ import annotations

import numpy as np
import pytest

from noe.control.constraints import QP_INF
from noe.control.mpc import MPCConfig
from noe.guidance.reference import StraightLineReference
from noe.obstacles import (
    AvoidanceConfig,
    Cylinder,
    ObstacleAvoidance,
    ObstacleSet,
    RangeSensor,
    Wire,
    derived_lead_m,
    place,
)
from noe.sim import Route, RunStatus, run_closed_loop

DT, N = 0.05, 200
SPEED = 10.0


def guidance(terrain, obstacles, speed=SPEED, **cfg):
    world = ObstacleSet(place(obstacles, terrain))
    return ObstacleAvoidance(world, terrain, (2000.0, 0.0), speed, 6.0, 0.5, AvoidanceConfig(**cfg))


def reference(terrain, position=(0.0, 0.0), speed=SPEED, n_steps=N):
    return StraightLineReference(terrain, (2000.0, 0.0), speed, 6.0).sample(position, n_steps, DT)


def test_sensor_sees_within_range_and_remembers(terrain):
    near, far = Cylinder(100.0, 0.0, 2.0, 10.0), Cylinder(400.0, 0.0, 2.0, 10.0)
    s = RangeSensor([near, far], range_m=150.0)
    assert s.update((0.0, 0.0, 0.0)) == [near]
    assert s.known == [near]
    assert s.update((300.0, 0.0, 0.0)) == [far]
    s.update((-1000.0, 0.0, 0.0))
    assert s.known == [near, far]  # remembered when out of range again
    s.reset()
    assert s.known == []
    wire = Wire(((140.0, -500.0), (140.0, 500.0)), (10.0, 10.0))
    assert RangeSensor([wire], 150.0).update((0.0, 0.0, 0.0)) == [wire]  # nearest point of the span counts


def test_unseen_obstacles_do_not_exist_for_the_controller(terrain):
    g = guidance(terrain, [Wire(((170.0, -100.0), (170.0, 100.0)), (15.0, 15.0))])
    g.sense((0.0, 0.0, 106.0), 0.0)
    ref, rows = g.shape((0.0, 0.0), reference(terrain), DT)
    assert len(rows) == 0 and np.all(ref.h == 106.0)


def test_wire_raises_the_floor_over_the_right_steps(terrain):
    """5 m/s, a 30 s horizon (150 m) so that the whole ramp (lead ≈ 48 m) and the floor are in it."""
    g = guidance(terrain, [Wire(((100.0, -100.0), (100.0, 100.0)), (15.0, 15.0))], speed=5.0,
                 constraint_horizon_s=30.0)
    g.sense((0.0, 0.0, 106.0), 0.0)
    base = reference(terrain, speed=5.0, n_steps=600)
    ref, rows = g.shape((0.0, 0.0), base, DT)
    # reference points within 10 m of the wire: n ∈ [90, 110] → steps k with k·0.5 m ∈ [90, 110]
    expected = np.nonzero(np.abs(base.n[1:] - 100.0) <= 10.0)[0] + 1
    assert np.array_equal(np.sort(rows.step), expected)
    assert np.all(rows.coeffs == [0.0, 0.0, 1.0, 0.0])
    assert np.allclose(rows.lower, 100.0 + 15.0 + 5.0) and np.all(rows.upper >= QP_INF)
    # the reference climbs before the floor: at the floor's steps it is floor + 2 m
    assert np.allclose(ref.h[expected], 122.0)
    lead = derived_lead_m(5.0, 122.0 - 106.0, 0.5, g.cfg)
    first_raised = base.n[np.nonzero(ref.h > 106.0 + 1e-9)[0][0]]
    assert 100.0 - 10.0 - lead - 1.0 <= first_raised <= 100.0 - 10.0 - lead + 2.0
    # only within the constraint horizon by default
    g2 = guidance(terrain, [Wire(((100.0, -100.0), (100.0, 100.0)), (15.0, 15.0))], speed=5.0)
    g2.sense((0.0, 0.0, 106.0), 0.0)
    _, rows2 = g2.shape((0.0, 0.0), base, DT)
    assert len(rows2) == 0  # k·dt ≥ 18 s > 5 s


def test_a_wire_taken_inside_its_lead_raises_the_reference_no_faster_than_the_vehicle_climbs(terrain):
    """A 15 m wire 60 m ahead at 18 m/s (its derived lead ≈ 160 m): the ramp's top is at the first step.
    Given the vehicle's height (106 m) and climb rate (0), the raised reference stays at or below
    106 + 2 m + ½·a_up·t² (a_up = ``climb_accel_mps2``), never below the unraised reference, and meets the
    ramp where the parabola passes it; without the height it is the ramp alone (the reach is off)."""
    wire = [Wire(((60.0, -100.0), (60.0, 100.0)), (15.0, 15.0))]
    base = reference(terrain, speed=18.0)
    g = guidance(terrain, wire, speed=18.0)
    g.sense((0.0, 0.0, 106.0), 0.0)
    ramp, _ = g.shape((0.0, 0.0), base, DT)
    assert ramp.h[1] - 106.0 > 10.0  # the cut-off ramp: > 10 m above the vehicle at once
    g = guidance(terrain, wire, speed=18.0)
    g.sense((0.0, 0.0, 106.0), 0.0)
    ref, rows = g.shape((0.0, 0.0), base, DT, altitude_m=106.0, climb_mps=0.0)
    t = np.arange(N + 1) * DT
    reach = 106.0 + 2.0 + 0.5 * AvoidanceConfig().climb_accel_mps2 * t**2
    np.testing.assert_allclose(ref.h, np.maximum(base.h, np.minimum(ramp.h, reach)), rtol=0, atol=1e-12)
    assert ref.h[1] - 106.0 < 2.01
    assert np.any(ref.h == ramp.h) and np.any((ref.h < ramp.h) & (ref.h > base.h))
    assert len(rows) > 0  # the floor over the wire is unchanged: the QP still has to clear it


def test_the_shifted_references_heading_has_no_spike_at_the_first_step(terrain):
    """The tree of the reach test (the vehicle in its window, the reference shifted up to 2 m aside at k = 1):
    the first segment runs from the vehicle's own unshifted position, so its heading change is the shift's
    jump, not the path's turn; ψ_ref[1] takes the next segment's, and the heading reference turns smoothly
    (measured before: ψ_ref[1] − ψ_ref[0] = 76° at 10 m/s and back by 74° at k = 2; now 2.4°, the path's own turn)."""
    g = guidance(terrain, [Cylinder(10.0, 2.0, 2.0, 15.0)])
    g.sense((0.0, 0.0, 106.0), 0.0)
    ref, _ = g.shape((0.0, 0.0), reference(terrain), DT)
    assert abs(ref.e[1]) > 0.1  # the first step is shifted
    jumps = np.abs(np.diff(ref.psi[:10]))
    assert np.max(jumps) < np.radians(5.0)


@pytest.mark.parametrize("tree_e, side", [(3.0, -1.0), (-3.0, 1.0)])
def test_lateral_bounds_on_the_vehicles_side(terrain, tree_e, side):
    """Tree 3 m right (east) of the line → an upper bound on e (pass left), and vice versa."""
    g = guidance(terrain, [Cylinder(40.0, tree_e, 2.0, 15.0)], bounds_reference="straight")
    g.sense((0.0, 0.0, 106.0), 0.0)
    ref, rows = g.shape((0.0, 0.0), reference(terrain), DT)
    assert len(rows) > 0
    # rows are side·e ≥ side·bound with coeffs side·[0, 1] in (n, e)
    assert np.allclose(rows.coeffs[:, :2], [0.0, side])
    bound = side * rows.lower
    assert np.allclose(bound, tree_e + side * 7.0)  # R = 2 m radius + 5 m margin
    assert side * (0.0 - tree_e) > 0.0  # the allowed side is the one the vehicle is on now ...
    assert np.all(side * (tree_e - bound) < 0.0)  # ... and the tree's centre is outside it
    along = ref.n[rows.step]
    assert along.min() >= 40.0 - 7.0 - 10.0 - 1e-6 and along.max() <= 40.0 + 7.0 + 10.0 + 1e-6


def test_shifted_reference_moves_sideways_no_faster_than_the_vehicle_can(terrain):
    """A tree sensed with the vehicle already in its window and inside its margin (2 m beside its centre
    line, R = 7 m): the reference is shifted to the band's edge + 2 m (e = 2 − 9 = −7 m) only as fast
    as the vehicle can move sideways — its offset at step k at most 2 m (``ref_above_floor_m``) + ½ a t²
    from the vehicle (a = ``lateral_accel_mps2``, t = k·dt) — not 7 m at the first step."""
    g = guidance(terrain, [Cylinder(10.0, 2.0, 2.0, 15.0)])
    g.sense((0.0, 0.0, 106.0), 0.0)
    ref, rows = g.shape((0.0, 0.0), reference(terrain), DT)
    assert len(rows) > 0
    k = np.arange(1, N + 1)
    offset = -ref.e[1:]  # west of the line: the vehicle's side (it is west of the tree's centre)
    reach = 2.0 + 0.5 * AvoidanceConfig().lateral_accel_mps2 * (k * DT) ** 2
    assert np.all(offset <= reach + 1e-9)
    assert offset[0] <= 2.1  # was 7 m at k = 1 before the reach limit
    window = ref.n[1:] <= 10.0 + 7.0 + 10.0  # along-track inside R + buffer of the tree
    full = window & (reach >= 7.0)
    assert np.any(full) and np.allclose(offset[full], 7.0)  # the band's edge + 2 m where reachable
    bound_e = rows.lower * rows.coeffs[:, 1]  # side·e ≥ side·bound, side = −1: e ≤ bound
    assert np.all(ref.e[rows.step] <= bound_e + 1e-9)  # the shifted reference is on the allowed side


def test_shifted_reference_of_a_tree_seen_far_ahead_reaches_the_band_edge(terrain):
    """Sighted 150 m ahead at 20 m/s the shift tapers in long before the tree (the reach limit does not
    bind): every reference point abeam of it is at the band's edge + 2 m."""
    g = guidance(terrain, [Cylinder(150.0, 2.0, 2.0, 15.0)], speed=20.0)
    g.sense((0.0, 0.0, 106.0), 0.0)
    ref, _ = g.shape((0.0, 0.0), reference(terrain, speed=20.0), DT)
    abeam = np.abs(ref.n[1:] - 150.0) <= 7.0 + 20.0
    assert np.any(abeam) and np.allclose(ref.e[1:][abeam], 2.0 - 9.0)


def test_waypoint_line_passes_through_the_vehicle_and_excludes_the_obstacle(terrain):
    g = guidance(terrain, [Cylinder(60.0, 1.0, 2.0, 15.0)], lateral="waypoint")
    g.sense((0.0, 0.0, 106.0), 0.0)
    ref, rows = g.shape((0.0, 0.0), reference(terrain), DT)
    c = rows.coeffs[0, :2]
    assert np.allclose(rows.coeffs[:, :2], c)
    assert c @ np.zeros(2) >= rows.lower[0]  # the vehicle's position is feasible
    assert c @ np.array([60.0, 1.0]) < rows.lower[0]  # the obstacle's centre is not
    w1 = np.array([60.0, 1.0 - 7.0])  # W1 on the vehicle's (west) side at the safe radius
    assert c @ w1 == pytest.approx(rows.lower[0] + 0.5)  # on the line (0.5 m tolerance toward the tree)
    assert g.info.diverted and np.min(ref.e) == pytest.approx(1.0 - 14.0, abs=0.5)  # through W2


def flight(terrain, obstacles, method="bounds", speed=SPEED, **cfg):
    route = Route((0.0, 0.0), (700.0, 0.0), speed)
    mpc = MPCConfig()
    g = ObstacleAvoidance(ObstacleSet(place(obstacles, terrain)), terrain, route.goal_ne, speed, route.agl_m,
                          mpc.dt * mpc.update_steps, AvoidanceConfig(lateral=method, **cfg))
    return run_closed_loop(terrain, route, mpc, obstacles=g)


FIELD = [Wire(((250.0, -100.0), (250.0, 100.0)), (15.0, 15.0), sag_m=1.0, name="line"),
         Cylinder(500.0, 2.0, 3.0, 20.0, name="tree")]


@pytest.mark.parametrize("method", ["bounds", "waypoint"])
@pytest.mark.parametrize("speed", [5.0, 15.0])
def test_flight_over_a_wire_and_around_a_tree(terrain, method, speed):
    result = flight(terrain, FIELD, method, speed)
    s = result.summary
    assert result.status is RunStatus.REACHED_GOAL, result.message
    assert s["obstacles_sensed"] == 2 and s["obstacle_count"] == 2
    assert s["min_wire_clearance_m"] >= 5.0  # wire margin kept (3-D distance ≥ vertical margin)
    assert s["min_cylinder_clearance_m"] >= 5.0 - 0.05  # lateral margin kept (QP tolerance)
    assert s["min_clearance_m"] > 0.0


def test_an_unsensed_tree_is_hit_and_named(terrain):
    result = flight(terrain, [Cylinder(200.0, 0.0, 3.0, 20.0, name="oak")], sensor_range_m=0.01)
    assert result.status is RunStatus.OBSTACLE_COLLISION
    assert "oak" in result.message and result.summary["min_obstacle_clearance_m"] < 0.0
    assert result.summary["obstacles_sensed"] == 0


def test_flying_under_a_wire_is_a_collision(terrain):
    result = flight(terrain, [Wire(((200.0, -50.0), (200.0, 50.0)), (15.0, 15.0), name="span")], sensor_range_m=0.01)
    assert result.status is RunStatus.OBSTACLE_COLLISION and "span" in result.message


def test_summary_without_obstacles_has_null_obstacle_keys(terrain):
    result = run_closed_loop(terrain, Route((0.0, 0.0), (60.0, 0.0), SPEED), MPCConfig())
    assert result.summary["min_obstacle_clearance_m"] is None and result.summary["obstacles_sensed"] == 0


@pytest.mark.parametrize("second_n, expected", [(70.0, -1.0), (140.0, 1.0)])
def test_a_tree_is_passed_on_the_far_side_when_its_own_side_is_an_unflyable_slalom(terrain, second_n, expected):
    """Tree A 1 m right of the line at 40 m (passed on the left: e ≤ 1 − 7 = −6 m) and tree B 2 m left of
    it at ``second_n``.  The vehicle is right of B's centre, but passing B on the right (e ≥ 5 m) asks for
    an 11 m sideways move between the two bands (R + buffer = 17 m each side of a tree at 10 m/s):
    at 70 m the bands overlap (the two bounds exclude each other at the same steps), so B is passed on the
    left too; at 140 m the 66 m between the bands is 6.6 s, where ¼·a_lat·T² = 62 m ≥ 11 m: flyable, and B
    is passed on the vehicle's own side."""
    g = guidance(terrain, [Cylinder(40.0, 1.0, 2.0, 15.0, name="A"), Cylinder(second_n, -2.0, 2.0, 15.0, name="B")],
                 bounds_reference="straight")
    g.sense((0.0, 0.0, 106.0), 0.0)
    g.shape((0.0, 0.0), reference(terrain), DT)  # both sensed here: the sides are fixed now
    assert g.info.sides == {"A": -1.0, "B": expected}
    at = (second_n - 30.0, 10.0 * expected)  # later, on the chosen side, with B's band inside the rows' 5 s
    ref, rows = g.shape(at, reference(terrain, position=at), DT)
    b_window = np.abs(ref.n[rows.step] - second_n) <= 7.0 + 10.0
    b_rows = b_window & (np.abs(ref.n[rows.step] - 40.0) > 7.0 + 10.0)  # B's rows alone
    assert np.any(b_rows)
    assert np.allclose(rows.coeffs[b_rows, 1], expected)  # side·e ≥ side·bound
    assert np.allclose(expected * rows.lower[b_rows], -2.0 + expected * 7.0)


def test_a_wire_sensed_inside_its_lead_gives_the_time_its_reference_needs_to_climb(terrain):
    """A 30 m wire 100 m ahead at 10 m/s (its derived lead is 0.5·… + 28/0.2 > 100 m): the zone's first sample and
    the time T with ½·a·(T − τ)² + ẇ₀·(T − τ) + 2 m = target − h (a = 1.5 m/s², τ = ``response_s`` = 1 s, the reach
    of the raised reference), target = 100 + 30 + 5 + 2 m over a vehicle at 106 m climbing 1 m/s."""
    g = guidance(terrain, [Wire(((100.0, -100.0), (100.0, 100.0)), (30.0, 30.0))])
    g.sense((0.0, 0.0, 106.0), 0.0)
    ref = reference(terrain)
    g.shape((0.0, 0.0), ref, DT, altitude_m=106.0, climb_mps=1.0)
    [(first, arrival)] = g.info.not_before
    assert first == int(np.argmax(np.abs(ref.n - 100.0) <= 10.0))  # the wire zone: 10 m either side in plan
    t = arrival - 1.0
    assert 0.5 * 1.5 * t * t + 1.0 * t + 2.0 == pytest.approx(137.0 - 106.0)

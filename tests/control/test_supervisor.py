"""The supervisor of issue 11 (noe.control.supervisor): QP health, the climb-away backup law, the
relinearise → backup → resume sequence, and its record in mpc.csv / summary.json."""

import math

import numpy as np
import pytest

from noe.control import (
    BasisMPC,
    MPCConfig,
    QPSolution,
    QPStatus,
    UpdateInfo,
    UpdateStatus,
    make_solver,
)
from noe.control.interface import OpenLoopCommands
from noe.control.supervisor import (
    A_VERTICAL_MAX,
    BACKUP_AGL_M,
    BACKUP_CLIMB_MAX_MPS,
    BACKUP_CLIMB_MPS,
    BACKUP_MIN_S,
    K_VSPEED,
    RETRY_STEP_SCALE,
    ClimbAwayLaw,
    HealthLimits,
    Supervisor,
    qp_health,
)
from noe.guidance import StraightLineReference
from noe.sim import HelicopterPlant, Route, RunResult, initial_state, run_closed_loop
from noe.sim.status import RunStatus
from noe.terrain import Flat, Ramp, SineHills
from noe.vehicle import HelicopterParams, State, trim_forward, velocity_ned

PARAMS = HelicopterParams()
DT = 0.05


# ------------------------------------------------------------------ the backup law


def bad_state(name: str, speed: float = 10.0) -> np.ndarray:
    """Trimmed level flight at ``speed`` north, 6 m over flat ground at 0 m, knocked into ``name``."""
    x, _ = trim_forward(speed, 0.0, PARAMS)
    x = np.array(x, dtype=float)
    x[State.D] = -6.0
    if name == "banked 45°":
        x[State.PHI] = math.radians(45.0)
    elif name == "pitched 20° nose down":
        x[State.THETA] = math.radians(-20.0)
    elif name == "rolling at 1 rad/s":
        x[State.P] = 1.0
    elif name == "tail first (heading 180° from the velocity)":
        x[State.PSI], x[State.U] = math.pi, -x[State.U]  # NED velocity kept, body turned round
    elif name == "heading turned 180° (body velocity kept)":
        x[State.PSI] = math.pi
    elif name == "all at once":
        x[State.PHI], x[State.THETA], x[State.P] = math.radians(45.0), math.radians(-20.0), 1.0
    return x


def fly_backup(x, seconds, law=None, terrain=None):
    """The law alone on the truth plant at 20 Hz (retargeted every 0.5 s, as the supervisor does)."""
    law = law or ClimbAwayLaw(PARAMS, DT, terrain if terrain is not None else Flat(0.0))
    law.engage(x)
    plant = HelicopterPlant(PARAMS, DT)
    X, U = [np.array(x)], []
    for k in range(round(seconds / DT)):
        if k % 10 == 0:
            law.retarget(X[-1])
        U.append(law.control(X[-1]))
        X.append(plant.step(X[-1], U[-1]))
    return np.arange(len(X)) * DT, np.array(X), np.array(U), law


# Measured time to |φ|, |θ| < 5° for good: 0.45 s (banked), 0.55 s (pitched), 0 (rolling: caught at
# 2.4°), 0.6 s (all at once); 4.2 s tail first (it must stop 10 m/s backwards with the nose up).
LEVEL_BY_S = {"banked 45°": 1.0, "pitched 20° nose down": 1.0, "rolling at 1 rad/s": 1.0,
              "tail first (heading 180° from the velocity)": 5.0, "heading turned 180° (body velocity kept)": 0.1,
              "all at once": 1.0}


@pytest.mark.parametrize("name", list(LEVEL_BY_S))
def test_backup_levels_holds_heading_and_climbs_to_the_safe_height(name):
    x0 = bad_state(name)
    t, X, U, law = fly_backup(x0, 20.0)
    att = np.maximum(np.abs(X[:, State.PHI]), np.abs(X[:, State.THETA]))
    late = t >= LEVEL_BY_S[name]
    assert np.all(att[late] < math.radians(5.0)), math.degrees(att[late].max())
    assert np.all(att < math.radians(60.0))  # never near the loop's 80° divergence limit
    heading_error = np.abs(np.angle(np.exp(1j * (X[:, State.PSI] - x0[State.PSI]))))
    assert heading_error.max() < math.radians(10.0)  # measured ≤ 7.2° (all at once)
    assert np.all(U >= PARAMS.u_min) and np.all(U <= PARAMS.u_max)
    # flat ground at 0 m: the safe height is BACKUP_AGL_M, reached and held without overshoot
    assert law.h_hold == pytest.approx(BACKUP_AGL_M)
    h = -X[:, State.D]
    assert abs(h[-1] - BACKUP_AGL_M) < 0.1 and h.max() < BACKUP_AGL_M + 0.1
    assert h.min() > 6.0 - 3.0  # the worst initial sink (20° nose down) costs < 3 m


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("speed, kick", [(25.0, "level"), (15.0, "banked 30°")])
def test_backup_holds_in_the_moderate_truth_world(seed, speed, kick):
    """The law in the moderate world's truth plant (a ±10 % vehicle, rotor aerodynamics, Dryden turbulence in a
    sheared 30 kt wind, 0.05–0.07 s actuator lags, rate limits, one period of command delay) for 20 s.  The
    gain designed without the delay diverged in all four of these (7–19 s; BACKUP_DELAY_STEPS' docstring);
    designed with it, it levels and climbs to its safe height."""
    from noe.world.truth import TruthPlant, world_preset

    atm, kw = world_preset("moderate", seed, PARAMS, dt=DT, terrain=Flat(0.0))
    plant = TruthPlant(dt=DT, atmosphere=atm, **kw)
    x, u = trim_forward(speed, 0.0, PARAMS)
    x = np.array(x, dtype=float)
    x[State.D] = -6.0
    if kick == "banked 30°":
        x[State.PHI] = math.radians(30.0)
    plant.reset(np.asarray(u, dtype=float))
    law = ClimbAwayLaw(PARAMS, DT, Flat(0.0))
    law.engage(x)
    tilt = []
    for k in range(400):
        if k % 10 == 0:
            law.retarget(x)
        x = plant.step(x, law.control(x))
        tilt.append(max(abs(x[State.PHI]), abs(x[State.THETA])))
    assert np.all(np.isfinite(x))
    assert max(tilt) < math.radians(45.0)
    assert max(tilt[-100:]) < math.radians(15.0)  # the last 5 s: level in the turbulence
    assert -x[State.D] == pytest.approx(BACKUP_AGL_M, abs=3.0)


@pytest.mark.parametrize("name", list(LEVEL_BY_S))
def test_backup_climbs_at_the_commanded_rate(name):
    """Tolerance: the vertical loop is first order with τ = 1/K_VS = 0.67 s, and the largest initial
    climb-rate error is ≈ 6.4 m/s (20° nose down at 10 m/s sinks 3.4 m/s), so 3 s after engaging the
    error is ≤ 6.4·e^(−3/τ) = 0.07 m/s < 0.1 m/s; the height loop lowers the command only within
    climb / K_H = 6 m of the target (measured: ≤ 0.076 m/s)."""
    law = ClimbAwayLaw(PARAMS, DT, Flat(0.0), agl_m=80.0)
    t, X, _, _ = fly_backup(bad_state(name), 35.0, law=law)
    h_dot = np.array([-velocity_ned(x)[2] for x in X])
    h = -X[:, State.D]
    window = (t >= 3.0) & (h < law.h_hold - 7.0)
    assert window.sum() > 200  # ≥ 10 s of steady climb checked
    tau = 1.0 / K_VSPEED
    assert np.max(np.abs(h_dot[window] - BACKUP_CLIMB_MPS)) < 6.4 * math.exp(-3.0 / tau) + 0.03


def test_backup_climbs_above_the_terrain_ahead():
    """A 10 % slope rising ahead: the held altitude is BACKUP_AGL_M above the highest terrain on the
    look-ahead (100 m at 10 m/s), and it only ever rises."""
    ramp = Ramp(math.atan(0.1), uphill_heading_rad=0.0)
    x = bad_state("level")
    x[State.D] = -6.0
    law = ClimbAwayLaw(PARAMS, DT, ramp)
    law.engage(x)
    assert law.h_hold == pytest.approx(0.1 * 100.0 + BACKUP_AGL_M, abs=0.05)
    _t, X, _, law = fly_backup(x, 20.0, law=law, terrain=ramp)
    clearance = -X[:, State.D] - ramp.elevation(X[:, State.N], X[:, State.E])
    assert clearance.min() > 3.0 and clearance[-1] > BACKUP_AGL_M - 1.0


def climb_onset_loss_m(deficit_mps: float) -> float:
    """AGL lost (m) while the vertical loop removes a climb-rate deficit Δw (m/s) toward a constant command:
    ∫ err dt with ė = −clip(K_VS·e, A_MAX) — at A_MAX until K_VS·e = A_MAX, then exponential with τ = 1/K_VS."""
    knee = A_VERTICAL_MAX / K_VSPEED
    if deficit_mps <= knee:
        return deficit_mps / K_VSPEED
    t1 = (deficit_mps - knee) / A_VERTICAL_MAX
    return 0.5 * (deficit_mps + knee) * t1 + knee / K_VSPEED


@pytest.mark.parametrize("slope", [0.1, 0.3, 0.6])
def test_backup_out_climbs_a_slope_rising_under_its_track(slope):
    """Engaged 6 m over a plane rising at ``slope`` along the track at 20 m/s: the terrain rises at 20·slope m/s
    under it, so the climb rate that keeps BACKUP_CLEAR_M (6 m) over every point ahead is exactly that —
    (T0 + slope·s + 6 − (T0 + 6)) / (s / 20) — raised from BACKUP_CLIMB_MPS (3 m/s) when steeper, capped at
    BACKUP_CLIMB_MAX_MPS.  Flown on the model plant from level flight, the AGL it loses is at most what the
    vertical loop's onset costs toward that constant rate (:func:`climb_onset_loss_m`; the retargets raise the
    rate as the clearance shrinks, which only helps), and the fixed 3 m/s law it replaces flies into the 0.3
    slope.  The 0.6 slope (12 m/s) outruns the cap: it is higher where the fixed law hits the slope, and 7 m/s
    faster once both have finished their onsets."""
    ramp = Ramp(math.atan(slope), uphill_heading_rad=0.0)
    x = bad_state("level", speed=20.0)
    x[State.D] = -6.0
    law = ClimbAwayLaw(PARAMS, DT, ramp)
    law.engage(x)
    speed = math.hypot(*velocity_ned(x)[:2])
    rise = slope * speed
    assert law.climb_now == pytest.approx(min(max(rise, BACKUP_CLIMB_MPS), BACKUP_CLIMB_MAX_MPS))
    _t, X, _, _ = fly_backup(x, 6.0, law=law, terrain=ramp)
    clearance = -X[:, State.D] - ramp.elevation(X[:, State.N], X[:, State.E])
    fixed = ClimbAwayLaw(PARAMS, DT, ramp)
    fixed.climb_rate_for = lambda *_a, **_k: BACKUP_CLIMB_MPS  # the law before: a fixed 3 m/s
    _t, X_old, _, _ = fly_backup(x, 6.0, law=fixed, terrain=ramp)
    old = -X_old[:, State.D] - ramp.elevation(X_old[:, State.N], X_old[:, State.E])
    if rise <= BACKUP_CLIMB_MAX_MPS:
        assert clearance.min() >= 6.0 - climb_onset_loss_m(rise) - 0.05  # 0.05 m: one step's sampling
    else:
        assert old.min() < 0.0
        hit = int(np.argmax(old < 0.0))
        assert clearance[hit] > old[hit]  # higher where the fixed law hits (both still in their 0.5 g onsets)
        # it never climbs slower (a higher command through the same loop), and from 3.5 s on both are within
        # 0.2 m/s of their rates (10 − 3.27 m/s at 0.5 g takes 1.37 s, then 3.27·e^(−(3.5 − 1.37)·1.5) = 0.13 m/s)
        assert clearance[-1] - old[-1] > (10.0 - BACKUP_CLIMB_MPS - 0.2) * (6.0 - 3.5)
    assert clearance.min() >= old.min() - 1e-9
    if slope == 0.3:
        assert old.min() < 0.0 < clearance.min()


def test_backup_climbs_over_an_obstacle_floor_the_reference_does_not_carry():
    """A wire's floor (h ≥ 40 m at step 40, 2 s ahead, as the obstacle guidance's altitude rows give it) over
    flat ground: without the rows the law holds BACKUP_AGL_M (20 m) and 3 m/s; with them it holds the floor and
    climbs at (40 − 6) / 2 s = 17 m/s, capped at BACKUP_CLIMB_MAX_MPS; a lateral row (a tree's) is not a floor.
    Flown, it passes higher at the floor's step than the law that ignores the rows (level flight 599 of the
    reliability campaign levelled off in the backup under its wire and flew into it)."""
    from noe.control.constraints import OutputConstraints

    x = bad_state("level", speed=10.0)
    rows = OutputConstraints(np.array([40, 60, 30]), np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                                                               [1.0, 0.0, 0.0, 0.0]]),
                             np.array([40.0, 35.0, 500.0]), np.full(3, 1e30))
    step, lower = rows.altitude_floors()
    np.testing.assert_array_equal(step, [40, 60])
    np.testing.assert_array_equal(lower, [40.0, 35.0])
    plain, walled = ClimbAwayLaw(PARAMS, DT, Flat(0.0)), ClimbAwayLaw(PARAMS, DT, Flat(0.0))
    plain.engage(x)
    walled.engage(x, None, rows)
    assert plain.h_hold == pytest.approx(BACKUP_AGL_M) and plain.climb_now == BACKUP_CLIMB_MPS
    assert walled.h_hold == pytest.approx(40.0)
    assert walled.climb_now == pytest.approx(min((40.0 - 6.0) / 2.0, BACKUP_CLIMB_MAX_MPS))
    far = OutputConstraints(np.array([400]), np.array([[0.0, 0.0, 1.0, 0.0]]), np.array([90.0]), np.array([1e30]))
    beyond = ClimbAwayLaw(PARAMS, DT, Flat(0.0))
    beyond.engage(x, None, far)  # 20 s ahead: past the look-ahead, not a target yet
    assert beyond.h_hold == pytest.approx(BACKUP_AGL_M)

    def fly(law, floors):
        law.engage(x, None, floors)
        plant, X = HelicopterPlant(PARAMS, DT), [np.array(x)]
        for k in range(80):
            if k % 10 == 0:
                law.retarget(X[-1], None, floors)
            X.append(plant.step(X[-1], law.control(X[-1])))
        return -np.array(X)[:, State.D]

    h_walled, h_plain = fly(ClimbAwayLaw(PARAMS, DT, Flat(0.0)), rows), fly(ClimbAwayLaw(PARAMS, DT, Flat(0.0)), None)
    # Both climb at their capped rates for the 2 s (the floor's 10 m/s, the plain law's 3 m/s toward 20 m), each
    # losing at most the vertical loop's onset (climb_onset_loss_m): measured 5.42 m apart, bound 4.71 m.
    bound = (2.0 * BACKUP_CLIMB_MAX_MPS - climb_onset_loss_m(BACKUP_CLIMB_MAX_MPS)) - (
        2.0 * BACKUP_CLIMB_MPS - climb_onset_loss_m(BACKUP_CLIMB_MPS))
    assert h_walled[40] - h_plain[40] > bound - 0.05  # 0.05 m: one step's sampling


# ------------------------------------------------------------------ QP health


class Recorder:
    """A QP adapter that keeps the last problem it was given."""

    def __init__(self):
        self.inner, self.last = make_solver("daqp"), None

    def solve(self, H, g, A, lower, upper, n_bounds=0, warm=None):
        self.last = (H.copy(), g.copy(), A.copy(), lower.copy(), upper.copy())
        return self.inner.solve(H, g, A, lower, upper, n_bounds=n_bounds, warm=warm)


@pytest.fixture(scope="module")
def healthy_update():
    """One recorded update of the default MPC, 6 m over SineHills at 10 m/s."""
    terrain = SineHills([(20.0, 400.0)])
    x, u = initial_state(terrain, Route((0.0, 0.0), (400.0, 0.0), 10.0), PARAMS)
    solver = Recorder()
    mpc = BasisMPC(PARAMS, terrain, u, MPCConfig(), solver=solver)
    ref = StraightLineReference(terrain, (400.0, 0.0), 10.0, 6.0).sample((0.0, 0.0), mpc.n_steps, DT)
    plan, info = mpc.step(x, ref)
    assert plan is not None and info.status is UpdateStatus.OPTIMAL
    pred = mpc.last_prediction
    return (*solver.last, pred.S.copy(), pred.X0.copy())


def test_qp_health_passes_a_recorded_healthy_update(healthy_update):
    assert qp_health(*healthy_update) is None


def test_qp_health_names_a_non_finite_H(healthy_update):
    H, *rest = healthy_update
    H = H.copy()
    H[3, 4] = np.nan
    assert qp_health(H, *rest) == "non-finite H"


def test_qp_health_names_an_indefinite_H(healthy_update):
    H, *rest = healthy_update
    w, V = np.linalg.eigh(H)
    bad = H - (w[0] + 1.0) * np.outer(V[:, 0], V[:, 0])  # smallest eigenvalue → −1
    problem = qp_health(bad, *rest)
    assert problem.startswith("H not positive definite (min eigenvalue -1")
    # numerically singular: an eigenvalue below 1e-14 of the largest is not resolved in double precision
    tiny = H - (w[0] - 1e-16 * w[-1]) * np.outer(V[:, 0], V[:, 0])
    assert qp_health(tiny, *rest).startswith("H not positive definite")


def test_qp_health_uses_cholesky_for_a_large_H():
    n = 100
    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    eig = np.linspace(1.0, 10.0, n)
    S, X0 = np.zeros((10, 4, n)), np.zeros((11, 12))
    good = (Q * eig) @ Q.T
    args = (np.zeros(n), np.zeros((0, n)), np.zeros(n), np.zeros(n), S, X0)
    assert qp_health(good, *args) is None
    eig[0] = -1.0
    assert qp_health((Q * eig) @ Q.T, *args) == "H not positive definite (Cholesky failed)"


def test_qp_health_names_huge_sensitivities(healthy_update):
    H, g, A, lo, hi, S, X0 = healthy_update
    assert np.max(np.abs(S)) < HealthLimits().max_sensitivity / 4  # the recorded update is well inside
    problem = qp_health(H, g, A, lo, hi, S * 1e4, X0)
    assert problem.startswith("sensitivity |S| = ") and "beyond 4e+05" in problem


def test_qp_health_names_a_nominal_that_tips_over_early(healthy_update):
    H, g, A, lo, hi, S, X0 = healthy_update
    tipped = X0.copy()
    tipped[50:, State.PHI] = math.radians(85.0)
    assert qp_health(H, g, A, lo, hi, S, tipped) == "nominal attitude 85° beyond 80° at step 50"
    late = X0.copy()
    late[195:, State.THETA] = math.radians(-120.0)  # past 80 % of the horizon: the QP corrects such tails
    assert qp_health(H, g, A, lo, hi, S, late) is None


# ------------------------------------------------------------------ the supervisor


class ScriptedInner(OpenLoopCommands):
    """An inner controller whose updates succeed or fail by script ('ok' / 'fail'), one entry per call."""

    n_steps, update_steps, dt = 21, 10, DT

    def __init__(self, script):
        self.script, self.calls, self.resets = list(script), 0, 0
        self.terrain = Flat(0.0)
        self.params = PARAMS

    def reset(self):
        self.resets += 1

    def floor(self, ground_m, ref, j):
        return ground_m

    def step(self, x, ref, extra=None):
        outcome = self.script[self.calls]
        self.calls += 1
        if outcome == "ok":
            return np.full((self.update_steps, 4), float(self.calls)), UpdateInfo(status=UpdateStatus.OPTIMAL)
        return None, UpdateInfo(status=UpdateStatus.MAX_ITER, detail=f"scripted failure {self.calls}")


def test_supervisor_relinearises_then_backs_up_then_resumes():
    inner = ScriptedInner(["ok", "fail", "ok",  # update 2: relinearised
                           "fail", "fail",  # update 3: backup
                           "fail",  # first try after BACKUP_MIN_S: still backup
                           "ok",  # resumed
                           "ok"])
    sup = Supervisor(inner)
    assert inner.resets == 1  # the supervisor's own reset
    x = bad_state("level")
    min_updates = round(BACKUP_MIN_S / (inner.update_steps * inner.dt))  # 6
    marks, plans = [], []
    for _update in range(4 + min_updates + 1):
        plan, info = sup.step(x, None)
        assert plan is not None and plan.shape == (10, 4) and info.status.ok
        marks.append(info.intervention)
        expected = sup.backup.control(x, advance=False) if sup.in_backup else None  # the law's, with its history
        plans.append((sup.in_backup, sup.actuate(0, x, plan), expected))
    assert marks == ["", "relinearised", "backup"] + ["backup"] * (min_updates - 1) + ["backup", "resumed", ""]
    assert inner.calls == 8  # not tried during the first BACKUP_MIN_S of backup
    assert inner.resets == 1 + 1 + 1 + 2  # relinearise, after the backup's failed retry, before each try
    for in_backup, u, expected in plans:
        if in_backup:  # the backup law's control at the measured state, not the commands
            np.testing.assert_array_equal(u, expected)
        else:
            assert np.all(u == u[0]) and u[0] >= 1.0  # the scripted commands
    assert sup.counts == {"relinearised": 1, "backup": min_updates + 1, "resumed": 1}


def test_the_backup_laws_controls_reach_the_inner_controllers_rate_rows():
    """While the backup law flies, the inner controller hears each control it flew (``note_applied``), so its
    thrust-rate rows resume from the rotor's thrust, not from the last command before the backup."""

    class Noting(ScriptedInner):
        def __init__(self, script):
            super().__init__(script)
            self.noted = []

        def note_applied(self, u):
            self.noted.append(np.array(u))

    inner = Noting(["fail", "fail"])  # the first update: relinearise, then the backup
    sup = Supervisor(inner)
    x = bad_state("level")
    _, info = sup.step(x, None)
    assert sup.in_backup and info.intervention == "backup"
    flown = [sup.actuate(j, x, None) for j in range(3)]
    assert len(inner.noted) == 3 and all(np.array_equal(a, b) for a, b in zip(inner.noted, flown))


class ScaledInner(ScriptedInner):
    """Every update succeeds, keeping the scripted share of its step (``UpdateInfo.step_scale``); the plan is
    the call's number, and ``snapshot`` / ``restore`` record what they were given."""

    def __init__(self, scales):
        super().__init__(["ok"] * len(scales))
        self.scales, self.state, self.restored = list(scales), "start", []

    def step(self, x, ref, extra=None):
        plan, info = super().step(x, ref, extra)
        info.step_scale = self.scales[self.calls - 1]
        self.state = f"after call {self.calls}"
        return plan, info

    def snapshot(self):
        return self.state

    def restore(self, snap):
        self.restored.append(snap)
        self.state = snap


def test_supervisor_retries_a_cut_step_from_trim_and_keeps_the_better():
    """A step cut to ≤ RETRY_STEP_SCALE is retried after a reset: the retry is kept (marked "relinearised")
    when it keeps more of its step, else the first update is restored and flown unmarked."""
    cut = RETRY_STEP_SCALE / 2.0
    inner = ScaledInner([1.0,  # a whole step: no retry
                         RETRY_STEP_SCALE, 1.0,  # cut to the threshold: retried, the retry kept
                         cut, cut])  # cut, and the retry no better: the first restored
    sup = Supervisor(inner)
    x = bad_state("level")
    marks, plans = [], []
    for _update in range(3):
        plan, info = sup.step(x, None)
        marks.append(info.intervention)
        plans.append(float(plan[0, 0]))
    assert marks == ["", "relinearised", ""]
    assert plans == [1.0, 3.0, 4.0]  # the retry's plan (call 3), then the first try's (call 4)
    assert inner.calls == 5 and inner.resets == 1 + 2  # the supervisor's own reset, one per retry
    assert inner.restored == ["after call 4"]  # the state right after the first try, not the retry's
    assert sup.counts["relinearised"] == 1


def test_mpc_snapshot_restore_undoes_an_update():
    """BasisMPC.snapshot / restore: an update, then reset + a second update, then restore: the next update
    is the one the first update alone leads to, bit for bit (the plan, the disturbance window)."""
    terrain = SineHills([(20.0, 400.0)])
    route = Route(start_ne=(0.0, 0.0), goal_ne=(400.0, 0.0), speed_mps=10.0)
    x0, u_trim = initial_state(terrain, route, PARAMS)
    ref = StraightLineReference(terrain, route.goal_ne, route.speed_mps, route.agl_m)

    def flown(retry: bool):
        mpc = BasisMPC(PARAMS, terrain, u_trim, MPCConfig(), x_trim=x0)
        plant = HelicopterPlant(PARAMS, DT)
        x = np.array(x0)
        plans = []
        for update in range(3):
            horizon = ref.sample((x[State.N], x[State.E]), mpc.n_steps, DT)
            plan, _ = mpc.step(x, horizon)
            if retry and update == 1:
                snap = mpc.snapshot()
                mpc.reset()
                other, _ = mpc.step(x, horizon)
                assert not np.array_equal(other, plan)  # from trim: a different update
                mpc.restore(snap)
            plans.append(plan)
            for j in range(mpc.update_steps):
                x = plant.step(x, mpc.actuate(j, x, plan))
        return plans

    for a, b in zip(flown(False), flown(True), strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_cut_step_retry_flies_the_speed_onset_at_55_kts():
    """The robustness grid's ``ahead_-50deg_55kts``: level at 55 kts, a −50° slope 300 m ahead, speed adaptation.
    Its first 20 s (the speed profile's onset and the slope's edge at n = 300 m): without the retry the
    shifted nominal kept 1/16 of every step from 2 s to 9 s, the vehicle pitched 58° nose down and rose
    22.8 m above its 6 m (measured at 530e863); with it the largest |AGL error| is 1.46 m (1.51 m before the
    speed cap of fbdb3b0)."""
    from noe.guidance.speed import SpeedAdaptation

    slope, speed = math.radians(-50.0), 55 * 0.514444
    route = Route((0.0, 0.0), (300.0 + 40.0 * speed, 0.0), speed)
    ground = Ramp(slope, 0.0, 0.0, level_m=300.0, bounds=(-2000.0, route.goal_ne[0] + 2000.0, -2000.0, 2000.0))
    x0, _ = initial_state(ground, route, PARAMS)
    r = run_closed_loop(ground, route, MPCConfig(), PARAMS, x0=x0, time_limit_s=20.0, supervise=True,
                        speed=SpeedAdaptation(ground, route.speed_mps))
    assert r.status is RunStatus.TIME_LIMIT, r.message
    assert "relinearised" in set(r.mpc["intervention"])
    assert np.max(np.abs(r.agl - route.agl_m)) < 2.0  # 1.46 m measured; 22.8 m without the retry
    assert np.max(np.abs(r.x[:, State.THETA])) < math.radians(30.0)  # 58° without the retry


class FailingSolver:
    """DAQP, but calls numbered in ``fail_calls`` (from 0) report a failure."""

    def __init__(self, fail_calls):
        self.inner, self.fail_calls, self.calls = make_solver("daqp"), set(fail_calls), 0

    def solve(self, H, g, A, lower, upper, n_bounds=0, warm=None):
        k, self.calls = self.calls, self.calls + 1
        if k in self.fail_calls:
            return QPSolution(None, QPStatus.MAX_ITER, 0, 0.0, detail=f"injected failure at call {k}")
        return self.inner.solve(H, g, A, lower, upper, n_bounds=n_bounds, warm=warm)


def test_supervised_flight_survives_failed_updates_and_records_them(tmp_path):
    """Solver failures injected into a real flight: unsupervised it ends there; supervised it reaches
    the goal, and mpc.csv / summary.json say what the supervisor did."""
    terrain = Flat(0.0)
    route = Route((0.0, 0.0), (400.0, 0.0), 10.0)
    x0, u_trim = initial_state(terrain, route, PARAMS)

    def controller(fails):
        return BasisMPC(PARAMS, terrain, u_trim, MPCConfig(), solver=FailingSolver(fails), x_trim=x0)

    plain = run_closed_loop(terrain, route, controller=controller({5}))
    assert plain.status is RunStatus.SOLVER_FAILURE
    # call 5 fails → relinearised (call 6); calls 10 and 11 fail → backup
    result = run_closed_loop(terrain, route, controller=controller({5, 10, 11}), supervise=True)
    assert result.status is RunStatus.REACHED_GOAL, result.message
    marks = list(result.mpc["intervention"])
    assert marks[5] == "relinearised" and marks[9] == "backup" and "resumed" in marks
    assert result.summary["interventions"] == {"relinearised": 1, "backup": 1, "resumed": 1}
    assert result.summary["backup_s"] == pytest.approx(BACKUP_MIN_S)
    assert result.mpc["status"][9] == "feedback"
    # while in backup the vehicle climbed toward the safe height
    t_backup = result.mpc["t"][9]
    during = (result.t > t_backup) & (result.t < t_backup + BACKUP_MIN_S)
    assert np.max(-result.x[during, State.D]) > -x0[State.D] + 3.0

    saved = result.save(tmp_path / "run")
    loaded = RunResult.load(saved)
    assert list(loaded.mpc["intervention"]) == marks
    # a run written before the columns existed still loads (interventions read as "", the
    # disturbance estimate as NaN): drop the last seven columns (intervention, dist_n/e/d/p/q/r)
    lines = (saved / "mpc.csv").read_text().splitlines()
    assert lines[0].split(",")[-7:] == ["intervention", "dist_n", "dist_e", "dist_d", "dist_p", "dist_q", "dist_r"]
    (saved / "mpc.csv").write_text("\n".join(",".join(line.split(",")[:-7]) for line in lines) + "\n")
    old = RunResult.load(saved)
    assert list(old.mpc["intervention"]) == [""] * len(marks)
    assert np.all(np.isnan(old.mpc["dist_d"])) and len(old.mpc["dist_d"]) == len(marks)
    assert np.all(np.isnan(old.mpc["dist_q"]))
    np.testing.assert_array_equal(old.mpc["t"], loaded.mpc["t"])


def test_supervisor_leaves_a_healthy_flight_unchanged():
    """The regression flight (tests/sim/regression_flight.py) supervised: the same flight to the bit."""
    terrain = SineHills([(20.0, 400.0)])
    route = Route(start_ne=(0.0, 0.0), goal_ne=(400.0, 0.0), speed_mps=10.0)
    plain = run_closed_loop(terrain, route, MPCConfig())
    supervised = run_closed_loop(terrain, route, MPCConfig(), supervise=True)
    assert supervised.status is plain.status is RunStatus.REACHED_GOAL
    np.testing.assert_array_equal(supervised.x, plain.x)
    np.testing.assert_array_equal(supervised.u, plain.u)
    assert set(supervised.mpc["intervention"]) == {""}
    assert supervised.summary["interventions"] == {"relinearised": 0, "backup": 0, "resumed": 0}
    assert supervised.summary["backup_s"] == 0.0


# ------------------------------------------------------------------ wiring


def test_scenario_key_switches_the_supervisor(monkeypatch):
    """``[sim] supervisor`` (default true, as ``noe fly`` flies) reaches run_closed_loop through mission.fly."""
    from types import SimpleNamespace

    import noe.mission
    from noe.errors import ConfigError
    from noe.scenario import scenario_from_dict

    assert scenario_from_dict({}).sim.supervisor is True
    assert scenario_from_dict({"sim": {"supervisor": False}}).sim.supervisor is False
    with pytest.raises(ConfigError, match=r"\[sim\] supervisor must be true or false"):
        scenario_from_dict({"sim": {"supervisor": "yes"}})
    seen = {}
    monkeypatch.setattr(noe.mission, "run_closed_loop", lambda *a, **k: seen.update(k))
    for value in (True, False):
        prepared = SimpleNamespace(scenario=scenario_from_dict({"sim": {"supervisor": value}}), terrain=None,
                                   route=None, mpc=None, params=None, frame=None, time_limit_s=1.0, settings={},
                                   reference=None, obstacles=None, speed=None, legs=[], truth=None)
        noe.mission.fly(prepared)
        assert seen["supervise"] is value

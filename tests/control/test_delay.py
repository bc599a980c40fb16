"""Transport-delay compensation (noe.control.delay): the commands in flight, the state they lead to, and the
Smith predictor's closed form — with the exact model, the compensated loop behind a pure delay flies the
delay-free loop one period later, state for state and command for command."""

from __future__ import annotations

import math

import numpy as np
import pytest

from noe.control import MPCConfig
from noe.control.delay import CommandDelay
from noe.errors import ConfigError
from noe.sim import HelicopterPlant, Route, initial_state, run_closed_loop
from noe.terrain import Ramp
from noe.vehicle import Control, HelicopterParams, State
from noe.world import TruthPlant

PARAMS = HelicopterParams()
DT = 0.05
ROUTE = Route((0.0, 0.0), (400.0, 0.0), 10.0)
TERRAIN = Ramp(math.radians(8.0), uphill_heading_rad=0.0, height_m=500.0)  # climbs toward north


def _trim():
    return initial_state(TERRAIN, ROUTE, PARAMS)


def test_no_delay_leads_nowhere():
    x, u = _trim()
    delay = CommandDelay(PARAMS, DT, 0, u)
    delay.sent(u + 1.0)
    assert delay.lead(x) is x


def test_lead_is_the_plant_stepped_through_the_commands_in_flight_in_order():
    """Two periods of delay: after sending a then b, the state when the next command acts is the plant's
    step under a, then under b (HelicopterPlant: the same compiled RK4, an independent caller)."""
    x, u_trim = _trim()
    plant = HelicopterPlant(PARAMS, DT)
    a, b = u_trim.copy(), u_trim.copy()
    a[Control.T_MR] *= 1.1
    b[Control.THETA_P] += 0.05
    delay = CommandDelay(PARAMS, DT, 2, u_trim)
    assert np.array_equal(delay.lead(x), plant.step(plant.step(x, u_trim), u_trim))  # the start's commands
    delay.sent(a)
    delay.sent(b)
    assert np.array_equal(delay.lead(x), plant.step(plant.step(x, a), b))
    assert not np.array_equal(delay.lead(x), plant.step(plant.step(x, b), a))


def test_lead_carries_the_disturbance_estimate():
    """A constant NED acceleration d in the model over one period of trim flight changes the led velocity
    by d·dt, less the drag's answer to that change within the step: the drag k_D‖V‖V changes by at most
    2 k_D ‖V‖ Δv, a relative 2 k_D ‖V‖ dt = 0.25 % at 10 m/s (measured 0.13 %)."""
    x, u = _trim()
    delay = CommandDelay(PARAMS, DT, 1, u)
    d = np.array([0.3, -0.2, 0.5])
    plain, biased = delay.lead(x), delay.lead(x, (*d, 0.0, 0.0, 0.0))
    from noe.vehicle import velocity_ned

    bound = 2.0 * PARAMS.k_D * np.linalg.norm(velocity_ned(x)) * DT
    assert velocity_ned(biased) - velocity_ned(plain) == pytest.approx(d * DT, rel=bound)


def test_delay_must_be_whole_periods():
    _, u = _trim()
    for bad in (-1, 1.5, "1"):
        with pytest.raises(ConfigError, match="whole number of control periods"):
            CommandDelay(PARAMS, DT, bad, u)
    with pytest.raises(ConfigError, match="command_delay_steps"):
        MPCConfig(command_delay_steps=11)  # more than N_U = 10


def test_compensated_loop_behind_a_pure_delay_is_the_delay_free_loop_one_period_later():
    """Truth = the model behind one period of transport delay.  The compensated controller sees
    x̃_k = F(x_k, u_{k−1}) = x_{k+1} (exact model, so its disturbance estimate stays 0), and x̃ evolves as
    the delay-free loop started from F(x_trim, u_trim): so the delayed flight's state k + 1 and command k
    are the delay-free flight's state k and command k.  Without the compensation the same delayed flight
    is another flight."""
    x_trim, u_trim = _trim()
    limit = 5.0
    free = run_closed_loop(TERRAIN, ROUTE, MPCConfig(), PARAMS, time_limit_s=limit,
                           x0=HelicopterPlant(PARAMS, DT).step(x_trim, u_trim))
    delayed = run_closed_loop(TERRAIN, ROUTE, MPCConfig(command_delay_steps=1), PARAMS, time_limit_s=limit,
                              plant=TruthPlant(PARAMS, DT, delay_s=DT))
    n = len(free.t) - 1
    assert n >= int(limit / DT) - 1
    assert np.array_equal(delayed.x[1 : n + 1], free.x[:n])
    assert np.array_equal(delayed.u[:n], free.u[:n])
    blind = run_closed_loop(TERRAIN, ROUTE, MPCConfig(), PARAMS, time_limit_s=limit,
                            plant=TruthPlant(PARAMS, DT, delay_s=DT))
    assert np.max(np.abs(blind.x[1 : n + 1, State.D] - free.x[:n, State.D])) > 1e-3

"""Transport-delay compensation: plan from the state at which the next command will act.

Why.  A command computed at step k reaches the rotor ``d`` control periods later on a real vehicle
(the flight computer's frame, the servo bus; the world presets' truth plant has one period,
``noe.world.truth.PRESET_DELAY_PERIODS``).  A controller that does not know it plans from a state
that is already d periods old, and both of its feedbacks see the delay as lost phase: the inner
loop's rate feedback (an LQR, noe.control.inner_loop) and the MPC's re-planning every update.
Measured on the reliability campaign (campaigns/reliability.toml): of six light/moderate-world
flights that diverged or hit the ground on flat and gentle legs — yaw-rate pulses at every update
growing into a tail-rotor saturation and a spin — all six reach the goal with the truth's delay
removed, none with its actuator lags removed; with the compensation five of the six reach.

What.  The textbook remedy for a known dead time, the Smith predictor (O. J. M. Smith, "Closer
control of loops with dead time", Chem. Eng. Prog. 53(5), 1957; for MPC, e.g. Camacho & Bordons,
*Model Predictive Control*, 2nd ed., §7.5): the commands already sent and not yet acting are known,
so the state when the next one acts is predicted with the model,

    x̃_k = F(… F(F(x_k, u_{k−d}), u_{k−d+1}) …, u_{k−1})   (d model steps, the disturbance estimate d̂ in F),

and the guidance, the MPC and its inner loop all work from x̃_k instead of x_k.  In that frame the
delay is gone: the plan's first command acts at x̃_k's time.  The MPC's disturbance estimator, fed
(x̃_k, u_k), sees the residual of the step that really acted, F(x_k, u_{k−d}) against the vehicle,
carried d steps on — the same residual as without a delay.

With d = 0 (the default) nothing is predicted and x̃ is x, so a flight is unchanged to the bit.  It is
opt-in (``[mpc] command_delay_s``) because on the whole reliability campaign it trades the divergences
(45 → 3) for lateral tracking under the moments the model does not have (reached 557 → 531 of the 667
light/moderate flights, collisions 49 → 74): docs/architecture.md has the figures.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from noe.control.disturbance import model_step
from noe.errors import ConfigError
from noe.vehicle import HelicopterParams
from noe.vehicle.kernels import ZERO_BIAS


class CommandDelay:
    """The commands in flight and the state they lead to (module docstring).

    ``params``: the model's vehicle; ``dt``: the control period (s); ``steps``: the transport delay d in
    control periods (≥ 0); ``u_start``: the command the actuators hold at the start (the delay line of a
    vehicle in steady flight is full of it)."""

    def __init__(self, params: HelicopterParams, dt: float, steps: int, u_start):
        if not (isinstance(steps, (int, np.integer)) and steps >= 0):
            raise ConfigError(f"the command delay must be a whole number of control periods ≥ 0, got {steps!r}")
        self.params, self.dt, self.steps = params, float(dt), int(steps)
        self._sent = deque((np.array(u_start, dtype=float) for _ in range(self.steps)), maxlen=max(self.steps, 1))

    def sent(self, u) -> None:
        """Record the command applied at this control step (it acts ``steps`` periods from now)."""
        if self.steps:
            self._sent.append(np.array(u, dtype=float))

    def lead(self, x: np.ndarray, bias=ZERO_BIAS) -> np.ndarray:
        """x̃: the state x (12,) carried through the ``steps`` commands in flight by the model with the input
        disturbance ``bias`` (6 floats, as :func:`noe.control.disturbance.model_step`); x itself (the same
        array) without a delay."""
        if not self.steps:
            return x
        p = self.params
        for u in self._sent:
            x = model_step(x, u, p.packed, p.u_min, p.u_max, self.dt, bias)
        return x

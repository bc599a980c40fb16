"""The generic helicopter of thesis §2.2: dynamics f(x, u, p), Jacobians, RK4
with exact sensitivities, and trim.  Conventions in docs/architecture.md and
:mod:`noe.vehicle.dynamics`.

``dynamics``, ``jacobians``, ``rk4_step*`` and ``rollout*`` here check their
arguments and run in the interpreter: they are the reference.  The compiled
kernels the plant and the MPC fly (same equations, same arithmetic, no
argument checks) are in :mod:`noe.vehicle.kernels`, not imported here."""

from noe.vehicle.dynamics import dynamics, jacobians
from noe.vehicle.integrate import rk4_step, rk4_step_sensitivity, rollout, rollout_sensitivity
from noe.vehicle.params import N_CONTROL, N_STATE, Control, HelicopterParams, KernelParams, State
from noe.vehicle.trim import body_to_ned, course_over_ground, trim_forward, trim_hover, velocity_ned

__all__ = [
    "State", "Control", "N_STATE", "N_CONTROL", "HelicopterParams", "KernelParams",
    "dynamics", "jacobians", "rk4_step", "rk4_step_sensitivity", "rollout",
    "rollout_sensitivity", "trim_hover", "trim_forward", "body_to_ned", "course_over_ground", "velocity_ned",
]

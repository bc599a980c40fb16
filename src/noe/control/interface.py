"""What the closed loop flies with: the :class:`Controller` protocol and its per-update record.

A controller is updated every ``update_steps`` control periods (``dt`` s) from
the state it is given, with the reference over its ``n_steps`` horizon
samples; it returns the next ``update_steps`` commands and an
:class:`UpdateInfo`, or ``None`` and an info whose status says why it has
none.  At every control step j of the update the loop asks
``actuate(j, x, commands)`` for the control to apply ([T_MR, θ_R, θ_P, T_TR])
at the measured state x: an open-loop controller returns ``commands[j]``
(:class:`OpenLoopCommands`), a pre-stabilised one adds its inner feedback.  The basis-function MPC
(:class:`noe.control.mpc.BasisMPC`), the standard MPC in both forms and the
LQR tracker (:class:`noe.control.lqr.LQRTracker`) implement it; the loop
(:func:`noe.sim.run_closed_loop`) knows nothing else about them.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from noe.control.constraints import OutputConstraints
    from noe.guidance.reference import ReferenceHorizon


class UpdateStatus(str, enum.Enum):
    """How one controller update ended; the value is what ``mpc.csv`` stores.

    The first four are a QP's outcomes (:class:`noe.control.qp.QPStatus` has the same values);
    ``feedback`` is a controller that solves no optimisation problem (LQR)."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    MAX_ITER = "max_iterations"
    FAILED = "failed"
    FEEDBACK = "feedback"

    @property
    def ok(self) -> bool:
        """True when the update produced controls."""
        return self in (UpdateStatus.OPTIMAL, UpdateStatus.FEEDBACK)


@dataclass
class UpdateInfo:
    """What one controller update did (times in s; QP figures 0 for a controller without a QP)."""

    status: UpdateStatus
    qp_iterations: int = 0
    qp_time_s: float = 0.0
    iteration_time_s: float = 0.0
    cost: float = math.nan  # the controller's horizon cost at its solution (MPC: linearised J)
    n_active: int = 0  # active inequality rows at the solution
    slack_m: float = 0.0  # largest predicted violation of a softened state constraint
    step_scale: float = 1.0  # share of the QP's step kept by the MPC's tilt backtracking (1: the whole step)
    detail: str = ""
    profile: dict[str, float] = field(default_factory=dict)  # s per stage (noe.control.mpc.PROFILE_STAGES)
    intervention: str = ""  # what a supervisor did (noe.control.supervisor): "", "relinearised", "backup", "resumed"
    disturbance: tuple[float, ...] | None = None  # input disturbance predicted with: NED acceleration (m/s²)
    # and body angular acceleration (rad/s²), 6 floats (noe.control.disturbance); None without an estimate

    def __post_init__(self):
        self.status = UpdateStatus(getattr(self.status, "value", self.status))


@runtime_checkable
class Controller(Protocol):
    """The interface :func:`noe.sim.run_closed_loop` flies (see the module docstring)."""

    n_steps: int  # reference samples of the horizon, N_P
    update_steps: int  # commands returned per update, N_U (one per control step)
    dt: float  # control period (s)

    def reset(self) -> None:
        """Forget everything from earlier updates (a new flight starts)."""

    def actuate(self, j: int, x: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """The control (4,) to apply at control step j of the update, at measured state x (12)."""

    def floor(self, ground_m: float, ref: "ReferenceHorizon", j: int) -> float:
        """The altitude floor (m MSL) in force j steps into the update, for the record."""

    def step(self, x: np.ndarray, ref: "ReferenceHorizon",
             extra: "OutputConstraints | None" = None) -> tuple[np.ndarray | None, UpdateInfo]:
        """Controls (update_steps, 4) for state ``x`` (12) and the reference, or None and why."""


class OpenLoopCommands:
    """``actuate`` of a controller whose commands are the controls (applied open-loop)."""

    def actuate(self, j: int, x: np.ndarray, commands: np.ndarray) -> np.ndarray:
        return commands[j]

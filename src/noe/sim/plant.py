"""The truth plant the controller flies.

By default the very equations the MPC predicts with (thesis §2.2.1), with
actuator saturation at the control limits; a mismatched or higher-fidelity
plant is another class with the same ``step(x, u) -> x_next``.
"""

from __future__ import annotations

import numpy as np

from noe.vehicle import HelicopterParams
from noe.vehicle.kernels import NU, NX, ZERO_WIND, rk4_step


def step_inputs(x, u, params: HelicopterParams) -> tuple[np.ndarray, np.ndarray]:
    """(x as a new float array the kernel may step in place, u saturated to the limits), shapes checked."""
    u = np.clip(np.asarray(u, dtype=float), params.u_min, params.u_max)
    x = np.array(x, dtype=float)
    if x.shape != (NX,) or u.shape != (NU,):
        raise ValueError(f"x must have shape ({NX},) and u ({NU},), got {x.shape} and {u.shape}")
    return x, u


class HelicopterPlant:
    """The generic helicopter integrated with RK4 (``n_sub`` sub-steps per control period, dt in s).

    Steps with the compiled kernel :func:`noe.vehicle.kernels.rk4_step`, the
    same arithmetic as the reference :func:`noe.vehicle.rk4_step` (bit for bit).
    """

    def __init__(self, params: HelicopterParams, dt: float, n_sub: int = 1, wind_ned=None):
        self.params = params
        self.dt = float(dt)
        self.n_sub = int(n_sub)
        self.wind_ned = None if wind_ned is None else np.asarray(wind_ned, dtype=float)
        if self.wind_ned is not None and self.wind_ned.shape != (3,):
            raise ValueError(f"wind_ned must have shape (3,) (m/s, NED), got {self.wind_ned.shape}")
        self._wind = ZERO_WIND if wind_ned is None else tuple(float(w) for w in self.wind_ned)

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State after one control period with ``u`` held (zero-order hold), saturated to limits; a new array."""
        x, u = step_inputs(x, u, self.params)  # the kernel steps x in place
        h = self.dt / self.n_sub
        for _ in range(self.n_sub):
            rk4_step(x, u, h, self.params.packed, self._wind, x)
        return x

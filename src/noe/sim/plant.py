"""The truth plant the controller flies.

By default the very equations the MPC predicts with (thesis §2.2.1), with
actuator saturation at the control limits; a mismatched or higher-fidelity
plant is another class with the same ``step(x, u) -> x_next``.
"""

from __future__ import annotations

import numpy as np

from noe.vehicle import HelicopterParams
from noe.vehicle.kernels import NU, NX, ZERO_WIND, rk4_step


def step_inputs(x, u, params: HelicopterParams, bounds: tuple[np.ndarray, np.ndarray] | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """(x as a new float array the kernel may step in place, u saturated to the limits), shapes checked;
    ``bounds``: (u_min, u_max) already taken from ``params`` (a plant keeps them: they are rebuilt per call)."""
    u_min, u_max = bounds if bounds is not None else (params.u_min, params.u_max)
    u = np.clip(np.asarray(u, dtype=float), u_min, u_max)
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
        self._bounds = (params.u_min, params.u_max)

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State after one control period with ``u`` held (zero-order hold), saturated to limits; a new array."""
        x, u = step_inputs(x, u, self.params, self._bounds)  # the kernel steps x in place
        h = self.dt / self.n_sub
        for _ in range(self.n_sub):
            rk4_step(x, u, h, self.params.packed, self._wind, x)
        return x

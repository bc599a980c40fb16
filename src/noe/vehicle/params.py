"""State/control indexing and the vehicle parameters (docs/architecture.md, thesis §2.2).

State ``x = [u, v, w, p, q, r, φ, θ, ψ, n, e, d]`` (12):
body velocities FRD (m/s), body rates (rad/s), Euler 3-2-1 angles (rad),
NED position (m; altitude ``h = -d``).

Control ``u = [T_MR, θ_R, θ_P, T_TR]`` (4): main-rotor specific thrust
(m/s²), roll cyclic (rad), pitch cyclic (rad), tail-rotor specific thrust
(m/s²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import IntEnum
from functools import cached_property
from typing import NamedTuple

import numpy as np

from noe.errors import ConfigError


class State(IntEnum):
    """Index of each state component in ``x`` (the one place the order lives)."""

    U = 0  #: body forward velocity (m/s)
    V = 1  #: body right velocity (m/s)
    W = 2  #: body down velocity (m/s)
    P = 3  #: roll rate (rad/s)
    Q = 4  #: pitch rate (rad/s)
    R = 5  #: yaw rate (rad/s)
    PHI = 6  #: roll angle φ (rad)
    THETA = 7  #: pitch angle θ (rad)
    PSI = 8  #: heading ψ from north, clockwise positive (rad)
    N = 9  #: north position (m)
    E = 10  #: east position (m)
    D = 11  #: down position (m); altitude h = -d


class Control(IntEnum):
    """Index of each control component in ``u``."""

    T_MR = 0  #: main-rotor specific thrust (m/s²), along body −z at zero cyclic
    THETA_R = 1  #: roll cyclic (rad), positive tilts the thrust to the right
    THETA_P = 2  #: pitch cyclic (rad), positive tilts the thrust forward
    T_TR = 3  #: tail-rotor specific thrust (m/s²), along body +y (right)


N_STATE = len(State)
N_CONTROL = len(Control)

# The same indices as plain ints, for the compiled kernels (numba folds module-level
# ints into constants).  Public through :mod:`noe.vehicle.kernels`.
X_U, X_V, X_W = int(State.U), int(State.V), int(State.W)
X_P, X_Q, X_R = int(State.P), int(State.Q), int(State.R)
X_PHI, X_THETA, X_PSI = int(State.PHI), int(State.THETA), int(State.PSI)
X_N, X_E, X_D = int(State.N), int(State.E), int(State.D)
U_TMR, U_THR, U_THP, U_TTR = (int(Control.T_MR), int(Control.THETA_R), int(Control.THETA_P),
                              int(Control.T_TR))
NX = N_STATE
NU = N_CONTROL
NXU = NX + NU
"""Columns of the stacked derivative [∂/∂x | ∂/∂u] (the Jacobian [A | B], the sensitivity S)."""


class KernelParams(NamedTuple):
    """The parameters the equations of motion use, as plain floats (SI, per unit mass).

    What :attr:`HelicopterParams.packed` returns and the kernels of
    :mod:`noe.vehicle.kernels` take (a NamedTuple: numba compiles attribute access
    on it, and it is still a tuple of floats for code that unpacks it).
    """

    g: float  #: gravitational acceleration (m/s²)
    Jxx: float  #: roll inertia per unit mass (m²)
    Jyy: float  #: pitch inertia per unit mass (m²)
    Jzz: float  #: yaw inertia per unit mass (m²)
    h_R: float  #: main-rotor hub above the CG (m)
    l_T: float  #: tail rotor behind the CG (m)
    k_D: float  #: drag coefficient per unit mass (1/m)
    k_w: float = 0.0  #: main-rotor thrust change per m/s of air-relative body-down velocity (s/m; 0: none)


@dataclass(frozen=True)
class HelicopterParams:
    """Parameters of the generic per-unit-mass helicopter (defaults: docs/architecture.md).

    All quantities are per unit mass: forces are accelerations and inertias
    are radii of gyration squared.
    """

    g: float = 9.80665
    """Gravitational acceleration (m/s²), along NED +z (down)."""
    Jxx: float = 0.15
    """Roll inertia per unit mass (m²)."""
    Jyy: float = 0.50
    """Pitch inertia per unit mass (m²)."""
    Jzz: float = 0.45
    """Yaw inertia per unit mass (m²)."""
    h_R: float = 0.5
    """Height of the main-rotor hub above the centre of gravity (m)."""
    l_T: float = 3.0
    """Distance of the tail rotor behind the centre of gravity (m)."""
    k_D: float = 0.0025
    """Drag coefficient per unit mass, ½ C_D ρ S / m (1/m); drag = −k_D ‖V_air‖ V_air."""
    thrust_max_g: float = 3.5
    """Upper limit of the main-rotor specific thrust, in multiples of g (—); lower limit is 0."""
    cyclic_max: float = math.radians(20.0)
    """Limit of |θ_R| and |θ_P| (rad)."""
    tail_thrust_max_g: float = 0.5
    """Limit of |T_TR|, in multiples of g (—)."""
    k_w: float = 0.0
    """Main-rotor heave damping (s/m): the thrust acts as T·max(0, 1 + k_w·w_air), w_air the air-relative
    body-down velocity — a climb (w < 0) loses thrust through the inflow.  0 (default): the thesis' vehicle;
    the world presets' rotor (noe.world.truth.RotorAero.thrust_per_mps) has 0.0456."""

    def __post_init__(self) -> None:
        for f in fields(self):
            val = getattr(self, f.name)
            if isinstance(val, bool) or not isinstance(val, (int, float, np.floating, np.integer)):
                raise ConfigError(
                    f"HelicopterParams.{f.name} must be a real number, got {val!r} "
                    f"({type(val).__name__})"
                )
            if not math.isfinite(float(val)):
                raise ConfigError(f"HelicopterParams.{f.name} must be finite, got {val!r}")
            object.__setattr__(self, f.name, float(val))
        positive = ("g", "Jxx", "Jyy", "Jzz", "h_R", "l_T", "thrust_max_g", "cyclic_max",
                    "tail_thrust_max_g")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ConfigError(
                    f"HelicopterParams.{name} must be > 0, got {getattr(self, name)!r}"
                )
        if self.k_w < 0.0:
            raise ConfigError(f"HelicopterParams.k_w must be >= 0 (a climb loses thrust), got {self.k_w!r}")
        if self.k_D < 0.0:
            raise ConfigError(f"HelicopterParams.k_D must be >= 0 (drag opposes motion), got {self.k_D!r}")
        if self.cyclic_max >= math.pi / 2:
            raise ConfigError(
                f"HelicopterParams.cyclic_max must be < π/2 rad (90°), got {self.cyclic_max!r} rad; "
                "did you pass degrees? use math.radians"
            )
        # Principal inertias of a real body satisfy the triangle inequalities.
        J = (self.Jxx, self.Jyy, self.Jzz)
        names = ("Jxx", "Jyy", "Jzz")
        for i in range(3):
            a, b = J[(i + 1) % 3], J[(i + 2) % 3]
            if J[i] > a + b:
                raise ConfigError(
                    f"HelicopterParams: inertias are not physically realisable: "
                    f"{names[i]}={J[i]} exceeds {names[(i + 1) % 3]}+{names[(i + 2) % 3]}={a + b} m²"
                )

    @cached_property
    def packed(self) -> KernelParams:
        """The dynamics parameters ``(g, Jxx, Jyy, Jzz, h_R, l_T, k_D, k_w)`` as a :class:`KernelParams`."""
        return KernelParams(self.g, self.Jxx, self.Jyy, self.Jzz, self.h_R, self.l_T, self.k_D, self.k_w)

    @property
    def u_min(self) -> np.ndarray:
        """Lower control bounds ``[0, −θmax, −θmax, −T_TRmax]`` (m/s², rad, rad, m/s²); a fresh array."""
        out = np.empty(N_CONTROL)
        out[Control.T_MR] = 0.0
        out[Control.THETA_R] = -self.cyclic_max
        out[Control.THETA_P] = -self.cyclic_max
        out[Control.T_TR] = -self.tail_thrust_max_g * self.g
        return out

    @property
    def u_max(self) -> np.ndarray:
        """Upper control bounds ``[3.5 g, θmax, θmax, T_TRmax]`` (m/s², rad, rad, m/s²); a fresh array."""
        out = np.empty(N_CONTROL)
        out[Control.T_MR] = self.thrust_max_g * self.g
        out[Control.THETA_R] = self.cyclic_max
        out[Control.THETA_P] = self.cyclic_max
        out[Control.T_TR] = self.tail_thrust_max_g * self.g
        return out

"""Control basis functions along the prediction horizon (thesis §4.3.2).

A basis is a matrix ``Φ`` of shape ``(N_P, n_b)``: column ``j`` is the
sequence β_j(i), i = 0 … N_P−1, that one scale factor α_j multiplies.  Each
control channel gets its own copy of the same basis, so the perturbation of
control channel ``c`` at step ``i`` is

    δu_c(i) = Σ_j Φ[i, j] · α[c·n_b + j]                        (thesis eq. 64)

Every column is normalised to a peak magnitude of 1, so α is the peak
perturbation in the control's own unit.  (Any normalisation gives the same
optimum; this one keeps α readable and the QP well scaled.)

Families (thesis §4.3.2.2):

- ``box``            pulses of n₁ = N_P/n_b steps (eq. 74); n_b = N_P is the
                     identity, i.e. standard MPC.
- ``overlap-box``    boxes of 2n₁ steps starting every n₁ steps, the last of
                     n₁ (eq. 75).
- ``tent``           ramps up over n₁ steps to a peak of 1 and down over the next
                     n₁ (eq. 76); the last tent peaks at the final step.
- ``chebyshev``      Chebyshev polynomials T_j(x), x ∈ [−1, 1] over the horizon.
- ``legendre``       Legendre polynomials P_j(x), x ∈ [−1, 1] over the horizon.
- ``laguerre-poly``  the thesis' Laguerre polynomials L_j(t) sampled at the
                     horizon time t = i·dt in seconds (its Fig. 4-9 axis).
- ``laguerre``       discrete Laguerre *functions* (Wang 2009, §3.2) with pole
                     ``a`` (default 0.97): l(i+1) = A_l l(i), l(0) = √β·[1, −a, a², …],
                     β = 1 − a².  The default of noe (docs/architecture.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev, laguerre, legendre

from noe.errors import ConfigError

DEFAULT_LAGUERRE_POLE = 0.97


def box(n_steps: int, n_basis: int) -> np.ndarray:
    """Box pulses (thesis eq. 74): column j is 1 on steps [j·n₁, (j+1)·n₁)."""
    edges = np.rint(np.linspace(0, n_steps, n_basis + 1)).astype(int)
    phi = np.zeros((n_steps, n_basis))
    for j in range(n_basis):
        phi[edges[j] : edges[j + 1], j] = 1.0
    return phi


def overlap_box(n_steps: int, n_basis: int) -> np.ndarray:
    """Overlapping boxes (thesis eq. 75): each spans 2n₁ steps, the last n₁."""
    edges = np.rint(np.linspace(0, n_steps, n_basis + 1)).astype(int)
    phi = np.zeros((n_steps, n_basis))
    for j in range(n_basis):
        stop = edges[min(j + 2, n_basis)]
        phi[edges[j] : stop, j] = 1.0
    return phi


def tent(n_steps: int, n_basis: int) -> np.ndarray:
    """Tents (thesis eq. 76): width n₁ = N_P/n_b each side, peak j at (j+1)·n₁ − 1."""
    width = n_steps / n_basis
    i = np.arange(n_steps)[:, None]
    peaks = (np.arange(n_basis)[None, :] + 1) * width - 1.0
    return np.clip(1.0 - np.abs(i - peaks) / width, 0.0, None)


def _unit_interval(n_steps: int) -> np.ndarray:
    return np.linspace(-1.0, 1.0, n_steps) if n_steps > 1 else np.zeros(1)


def chebyshev_poly(n_steps: int, n_basis: int) -> np.ndarray:
    """Chebyshev polynomials T_0 … T_{n_b−1} over the horizon mapped to [−1, 1]."""
    return chebyshev.chebvander(_unit_interval(n_steps), n_basis - 1)


def legendre_poly(n_steps: int, n_basis: int) -> np.ndarray:
    """Legendre polynomials P_0 … P_{n_b−1} over the horizon mapped to [−1, 1]."""
    return legendre.legvander(_unit_interval(n_steps), n_basis - 1)


def laguerre_poly(n_steps: int, n_basis: int, dt: float) -> np.ndarray:
    """Laguerre polynomials L_0 … L_{n_b−1} at horizon time t = i·dt (s), thesis eq. 92."""
    return laguerre.lagvander(np.arange(n_steps) * dt, n_basis - 1)


def laguerre_functions(n_steps: int, n_basis: int, pole: float) -> np.ndarray:
    """Discrete Laguerre functions (Wang 2009, eqs. 3.10–3.12) with pole 0 < a < 1.

    Invariant: the columns are orthonormal over an infinite horizon
    (Σ_i l_j(i) l_k(i) = δ_jk); truncated at N_P steps they stay nearly so
    when a^N_P ≪ 1.
    """
    if not 0.0 < pole < 1.0:
        raise ConfigError(f"Laguerre pole must lie in (0, 1), got {pole}")
    beta = 1.0 - pole**2
    a_l = np.diag(np.full(n_basis, pole))
    for row in range(n_basis):
        for col in range(row):
            a_l[row, col] = (-pole) ** (row - col - 1) * beta
    phi = np.empty((n_steps, n_basis))
    phi[0] = np.sqrt(beta) * (-pole) ** np.arange(n_basis)
    for i in range(1, n_steps):
        phi[i] = a_l @ phi[i - 1]
    return phi


FAMILIES = ("laguerre", "laguerre-poly", "box", "overlap-box", "tent", "chebyshev", "legendre")


@dataclass(frozen=True)
class BasisSpec:
    """Which basis: family name, members per control channel, Laguerre pole."""

    family: str = "laguerre"
    n_basis: int = 5
    pole: float = DEFAULT_LAGUERRE_POLE

    def label(self) -> str:
        """Short human-readable label, e.g. ``laguerre:5 (a=0.97)``."""
        extra = f" (a={self.pole:g})" if self.family == "laguerre" else ""
        return f"{self.family}:{self.n_basis}{extra}"


def basis_matrix(spec: BasisSpec, n_steps: int, dt: float) -> np.ndarray:
    """The per-channel basis Φ (n_steps × n_b), columns normalised to peak 1.

    Raises ConfigError for an unknown family, a count outside 1 … n_steps, or a
    numerically rank-deficient matrix (the thesis requires B full rank).
    """
    if spec.family not in FAMILIES:
        raise ConfigError(f"unknown basis family {spec.family!r}; choose one of {', '.join(FAMILIES)}")
    if not 1 <= spec.n_basis <= n_steps:
        raise ConfigError(
            f"basis count must be between 1 and the horizon length N_P = {n_steps}, got {spec.n_basis}"
        )
    builders = {
        "box": lambda: box(n_steps, spec.n_basis),
        "overlap-box": lambda: overlap_box(n_steps, spec.n_basis),
        "tent": lambda: tent(n_steps, spec.n_basis),
        "chebyshev": lambda: chebyshev_poly(n_steps, spec.n_basis),
        "legendre": lambda: legendre_poly(n_steps, spec.n_basis),
        "laguerre-poly": lambda: laguerre_poly(n_steps, spec.n_basis, dt),
        "laguerre": lambda: laguerre_functions(n_steps, spec.n_basis, spec.pole),
    }
    phi = builders[spec.family]()
    peak = np.max(np.abs(phi), axis=0)
    if np.any(peak == 0.0):
        raise ConfigError(f"basis {spec.label()} has an all-zero column over {n_steps} steps")
    phi = phi / peak
    rank = np.linalg.matrix_rank(phi)
    if rank < spec.n_basis:
        raise ConfigError(
            f"basis {spec.label()} is rank-deficient over {n_steps} steps (rank {rank}); "
            f"use fewer members or another family"
        )
    return phi

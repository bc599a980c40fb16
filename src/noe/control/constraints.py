"""Linear constraints on the predicted outputs, step by step along the horizon.

Obstacles (and anything else that shapes the safe envelope) hand the MPC rows

    lower_i ≤ c_i · y_{k_i} ≤ upper_i,       y = [n, e, h, ψ],  k_i ∈ 1 … N_P

e.g. a wire: c = [0, 0, 1, 0], lower = wire top + margin; a lateral bound on
one side of a tree: c = unit normal of the bounding line in (n, e).  With
Y_k = Y₀_k + S_k α they become rows of the QP in α:

    lower_i − c_i·Y₀_{k_i} ≤ (c_i S_{k_i}) α ≤ upper_i − c_i·Y₀_{k_i}
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from noe.errors import ConfigError

QP_INF = 1e30
"""Bound magnitude that every supported QP package reads as 'no bound'."""


@dataclass(frozen=True)
class OutputConstraints:
    """Rows ``lower ≤ coeffs · y[step] ≤ upper`` (step is 1-based: 1 … N_P)."""

    step: np.ndarray  # (m,) int
    coeffs: np.ndarray  # (m, 4) on [n, e, h, ψ]
    lower: np.ndarray  # (m,) use -QP_INF for none
    upper: np.ndarray  # (m,) use +QP_INF for none

    def __post_init__(self):
        m = len(self.step)
        shapes = (np.shape(self.coeffs) == (m, 4), np.shape(self.lower) == (m,), np.shape(self.upper) == (m,))
        if not all(shapes):
            raise ConfigError(
                f"output constraints need step (m,), coeffs (m, 4), lower (m,), upper (m,); got "
                f"{np.shape(self.step)}, {np.shape(self.coeffs)}, {np.shape(self.lower)}, {np.shape(self.upper)}"
            )

    @classmethod
    def empty(cls) -> "OutputConstraints":
        return cls(np.zeros(0, dtype=int), np.zeros((0, 4)), np.zeros(0), np.zeros(0))

    def __len__(self) -> int:
        return len(self.step)

    @staticmethod
    def concat(parts) -> "OutputConstraints":
        """All rows of several constraint sets."""
        parts = [p for p in parts if p is not None and len(p)]
        if not parts:
            return OutputConstraints.empty()
        return OutputConstraints(
            np.concatenate([p.step for p in parts]),
            np.vstack([p.coeffs for p in parts]),
            np.concatenate([p.lower for p in parts]),
            np.concatenate([p.upper for p in parts]),
        )

    def altitude_floors(self) -> tuple[np.ndarray, np.ndarray]:
        """(step, lower): the rows that bound the altitude alone from below (coeffs [0, 0, 1, 0]: h_k ≥ lower,
        m MSL) — the obstacles' floors, e.g. a wire's."""
        alone = np.all(self.coeffs == (0.0, 0.0, 1.0, 0.0), axis=1) & (self.lower > -QP_INF)
        return self.step[alone], self.lower[alone]

    def qp_rows(self, Y0: np.ndarray, S: np.ndarray, n_steps: int):
        """(A, lower, upper) of these rows in α, given Y₀ (N_P, 4) and S (N_P, 4, n_α)."""
        if np.any((self.step < 1) | (self.step > n_steps)):
            raise ConfigError(f"output constraint steps must lie in 1 … {n_steps}, "
                              f"got {self.step.min()} … {self.step.max()}")
        k = self.step - 1
        A = np.einsum("mi,min->mn", self.coeffs, S[k])
        offset = np.einsum("mi,mi->m", self.coeffs, Y0[k])
        return A, self.lower - offset, self.upper - offset

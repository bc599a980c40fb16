"""Target-pointing ψ reference (thesis §3.3, eq. 14).

Wraps any reference and replaces its heading with the bearing from each
reference point to a fixed target, ψ_k = atan2(e_T − e_k, n_T − n_k), so the
nose stays on the target while the path is flown (side-slip flight).  The
samples are unwrapped along the horizon so the cost never sees a 2π jump.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from noe.guidance.reference import accepts_course


class TargetPointingReference:
    """``base`` (anything with ``sample``) with ψ pointed at ``target_ne`` (m)."""

    def __init__(self, base, target_ne):
        self.base = base
        self.target = np.asarray(target_ne, dtype=float)

    def __getattr__(self, name):  # direction(), goal, speed, ... of the wrapped reference
        return getattr(self.base, name)

    def sample(self, position_ne, n_steps: int, dt: float, course: float | None = None):
        kw = {"course": course} if accepts_course(self.base) else {}
        ref = self.base.sample(position_ne, n_steps, dt, **kw)
        psi = np.unwrap(np.arctan2(self.target[1] - ref.e, self.target[0] - ref.n))
        return replace(ref, psi=psi)

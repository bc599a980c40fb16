"""The atmosphere the truth plant flies through: sheared mean wind, Dryden turbulence, discrete gusts.

Low-altitude model of MIL-F-8785C §3.7 / MIL-HDBK-1797 (h < 1000 ft; the
forms as implemented by MathWorks' Aerospace Blockset, "Dryden Wind Turbulence
Model (Continuous)" and "Wind Shear Model").  Heights ``h`` are above ground
level (AGL), from a terrain with ``elevation(n, e)`` (m MSL) or, without one,
``h = −d``.  SI everywhere except where the standard's formulas are written in
feet, converted here once (``FT_M``).

* **Mean wind with shear** (MIL-F-8785C §3.7.3.3): speed ``W(h) = W20 ·
  ln(h/z0) / ln(20 ft/z0)``, ``z0 = 0.15 ft`` for category C (terminal)
  flight, 2.0 ft otherwise (``roughness_m``); ``h`` clamped to [3, 1000] ft.
  Horizontal, blowing *from* ``direction_from_deg`` (meteorological, degrees
  clockwise from north), so the NED wind is ``W(h)·[−cos χ, −sin χ, 0]``.
* **Dryden turbulence**, low altitude (h in ft, clamped to [10, 1000] ft):
  ``σ_w = 0.1 W20``, ``σ_u/σ_w = σ_v/σ_w = 1/(0.177 + 0.000823 h)^0.4``,
  ``L_w = h``, ``L_u = L_v = h/(0.177 + 0.000823 h)^1.2``; W20 = 15 / 30 / 45
  kt for light / moderate / severe (``W20_KT``).  One-sided spatial spectra
  (Ω in rad/m, ∫₀^∞ Φ dΩ = σ²; :func:`dryden_psd`):

      Φ_u = σ_u² (2L_u/π) / (1 + (L_u Ω)²)
      Φ_v = σ_v² (L_v/π) (1 + 3(L_v Ω)²) / (1 + (L_v Ω)²)²     (Φ_w the same with σ_w, L_w)
      Φ_p = (σ_w²/L_w) 0.8 (π L_w/(4b))^{1/3} / (1 + (4bΩ/π)²)
      Φ_q = Ω² / (1 + (4bΩ/π)²) · Φ_w,     Φ_r = Ω² / (1 + (3bΩ/π)²) · Φ_v

  with ``b`` the rotor diameter (the standard's span).  The linear components
  ``u_g, v_g, w_g`` are in the mean-wind axes (u along the horizontal mean
  wind, v horizontal to its right, w down) as the standard's low-altitude
  model has them; the angular ones in body axes with the sign convention of
  Etkin (and the standard's upper signs): ``p_g = ∂w_g/∂y``, ``q_g =
  −∂w_g/∂x``, ``r_g = ∂v_g/∂x``, so that the rotor feels the air-relative
  rates ``ω − ω_g``.
* **Spatially frozen** (Taylor's hypothesis): the shaping filters run in the
  distance ``s`` flown through the air, ``ds = ‖V_ned − W_mean‖ dt`` (the
  airspeed at the previous sample), as spatial state-space systems
  ``dz/ds = A z + B η(s)`` driven by unit white noise; each step of path
  length ``Δs`` is discretised *exactly*: ``z ← e^{AΔs} z + w``,
  ``w ~ N(0, Q_d)``, ``Q_d = ∫₀^{Δs} e^{Aτ}BBᵀe^{Aᵀτ} dτ`` (Van Loan 1978),
  drawn from a seeded ``numpy.random.Generator`` (e^M by scaling and squaring, to
  round-off: scipy's ``expm`` of the same block matrix to ~1e-15; the four filters
  in one compiled call per step, since h and the airspeed change every step); the filters have unit
  variance and ``σ(h)`` scales their output.  At the first sample the state is
  drawn from its stationary distribution.  A zero airspeed freezes the field.
* **Discrete gusts** (MIL-F-8785C §3.7.4, :class:`Gust`): ``v = (v_m/2)(1 −
  cos(π x/d_m))`` for ``0 ≤ x ≤ d_m``, ``v_m`` beyond ("ramp", the standard's
  form) or back to 0 over a second ``d_m`` ("pulse"), ``x = s − start``.

Von Kármán spectra are not implemented (Dryden only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import scipy.linalg

from noe.errors import ConfigError
from noe.units import KNOT_MPS
from noe.vehicle.kernels import ground_velocity
from noe.world.sensors import elevation_at

FT_M = 0.3048
"""One foot in m (exact)."""
Z0_CATEGORY_C_M = 0.15 * FT_M
"""Surface roughness length of MIL-F-8785C's shear profile for category C flight phases (m)."""
Z0_OTHER_M = 2.0 * FT_M
"""Surface roughness length for the other flight phases (m)."""
W20_KT = {"calm": 0.0, "light": 15.0, "moderate": 30.0, "severe": 45.0}
"""Wind speed at 20 ft (kt) of the standard's low-altitude turbulence intensities."""
TURBULENCE_H_MIN_FT = 10.0
"""Lower clamp of the height in the low-altitude Dryden model (ft)."""
SHEAR_H_MIN_FT = 3.0
"""Lower clamp of the height in the shear profile (ft)."""
LOW_ALTITUDE_H_MAX_FT = 1000.0
"""Upper limit of the low-altitude model (ft); heights above are clamped to it."""
ROTOR_DIAMETER_M = 5.0
"""Default span b of the angular turbulence: the truth vehicle's rotor diameter (m, ``RotorAero.radius_m`` × 2)."""


# ------------------------------------------------------------------------ the standard's closed forms


def shear_speed(w20_mps: float, h_m: float, roughness_m: float = Z0_CATEGORY_C_M) -> float:
    """Mean wind speed (m/s) at ``h_m`` m AGL, ``W20 ln(h/z0)/ln(20 ft/z0)``, h clamped to [3, 1000] ft."""
    h_ft = min(max(h_m / FT_M, SHEAR_H_MIN_FT), LOW_ALTITUDE_H_MAX_FT)
    z0_ft = roughness_m / FT_M
    return w20_mps * math.log(h_ft / z0_ft) / math.log(20.0 / z0_ft)


def dryden_low_altitude(h_m: float, w20_mps: float) -> tuple[float, float, float, float, float, float]:
    """(σ_u, σ_v, σ_w (m/s), L_u, L_v, L_w (m)) of the low-altitude Dryden model at ``h_m`` m AGL.

    ``w20_mps``: the wind speed at 20 ft that sets the intensity (m/s); h clamped to [10, 1000] ft.
    """
    h = min(max(h_m / FT_M, TURBULENCE_H_MIN_FT), LOW_ALTITUDE_H_MAX_FT)  # ft
    c = 0.177 + 0.000823 * h
    sigma_w = 0.1 * w20_mps
    sigma_uv = sigma_w / c**0.4
    l_uv = h / c**1.2 * FT_M
    return sigma_uv, sigma_uv, sigma_w, l_uv, l_uv, h * FT_M


def dryden_psd(component: str, omega, sigma: float, length_m: float, span_m: float | None = None):
    """One-sided Dryden spectrum Φ(Ω) of ``component`` ∈ u, v, w, p, q, r at spatial frequencies Ω (rad/m).

    Linear components: (m/s)²/(rad/m), ``sigma`` (m/s) and ``length_m`` their own σ, L.  Angular
    (rad/s)²/(rad/m): p and q take σ_w, L_w; r takes σ_v, L_v; all three need ``span_m`` (b, m).
    """
    om = np.asarray(omega, dtype=float)
    s2, L = sigma * sigma, length_m
    if component == "u":
        return s2 * (2.0 * L / math.pi) / (1.0 + (L * om) ** 2)
    if component in ("v", "w"):
        x2 = (L * om) ** 2
        return s2 * (L / math.pi) * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
    if span_m is None:
        raise ConfigError(f"the angular Dryden spectrum {component!r} needs the span b (m)")
    b = span_m
    if component == "p":
        return s2 / L * 0.8 * (math.pi * L / (4.0 * b)) ** (1.0 / 3.0) / (1.0 + (4.0 * b * om / math.pi) ** 2)
    if component == "q":
        return om**2 / (1.0 + (4.0 * b * om / math.pi) ** 2) * dryden_psd("w", om, sigma, L)
    if component == "r":
        return om**2 / (1.0 + (3.0 * b * om / math.pi) ** 2) * dryden_psd("v", om, sigma, L)
    raise ConfigError(f"Dryden component must be one of u, v, w, p, q, r, got {component!r}")


# ------------------------------------------------------------------------ shaping filters in distance


def _second_order(L: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit-σ spatial filter of Φ_v/Φ_w: H(s) = √L (1 + √3 L s)/(1 + L s)², controllable canonical form."""
    A = np.array([[0.0, 1.0], [-1.0 / L**2, -2.0 / L]])
    B = np.array([0.0, 1.0])
    C = L**-1.5 * np.array([1.0, math.sqrt(3.0) * L])
    return A, B, C


def _with_rate(L: float, ell: float, sign: float) -> tuple[np.ndarray, np.ndarray]:
    """[v or w filter | its rate]: z = (x1, x2, y_rate), dy_rate/ds = (sign·d(C x)/ds − y_rate)/ℓ.

    Returns (A 3×3, B 3); outputs C_lin = [C, 0] and C_rate = [0, 0, 1].  The rate channel is the
    standard's H_q = −s/(1 + (4b/π)s) H_w (sign −1, ℓ = 4b/π) or H_r = s/(1 + (3b/π)s) H_v (+1, 3b/π).
    """
    A2, B2, C2 = _second_order(L)
    A = np.zeros((3, 3))
    A[:2, :2] = A2
    A[2, :2] = sign * (C2 @ A2) / ell
    A[2, 2] = -1.0 / ell
    B = np.zeros(3)
    B[:2] = B2
    B[2] = sign * (C2 @ B2) / ell
    return A, B


@numba.njit(cache=True)
def _matmul(a, b):
    """a @ b of small square matrices by explicit loops (numba's ``@`` goes through BLAS, whose call costs more
    than the 6×6 product)."""
    n = a.shape[0]
    out = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            aik = a[i, k]
            if aik != 0.0:
                for j in range(n):
                    out[i, j] += aik * b[k, j]
    return out


@numba.njit(cache=True)
def _expm(M):
    """e^M of a small matrix: scaling and squaring with an 18-term Taylor series (error ~1e-16 at ‖M/2^k‖ ≤ ½)."""
    n = M.shape[0]
    norm = np.abs(M).sum(axis=1).max()
    k = 0
    while norm > 0.5:
        norm *= 0.5
        k += 1
    X = M / 2.0**k
    E = np.eye(n)
    term = np.eye(n)
    for j in range(1, 19):
        term = _matmul(term, X) / j
        E = E + term
    for _ in range(k):
        E = _matmul(E, E)
    return E


@numba.njit(cache=True)
def _van_loan(A, B, ds):
    """(Φ = e^{AΔs}, S with S Sᵀ = Q_d = ∫₀^Δs e^{Aτ}BBᵀe^{Aᵀτ}dτ) for unit white noise (Van Loan 1978).

    e^M of M = [[−A, BBᵀ], [0, Aᵀ]] Δs is [[·, F12], [0, F22]] with F22 = Φᵀ and Q_d = F22ᵀ F12; S = V Λ^½ from
    Q_d's eigendecomposition (the square root the flights' normals are drawn through)."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A * ds
    M[:n, n:] = np.outer(B, B) * ds
    M[n:, n:] = A.T * ds
    E = _expm(M)
    phi = E[n:, n:].T.copy()
    q = _matmul(phi, E[:n, n:].copy())
    q = 0.5 * (q + q.T)
    lam, vec = np.linalg.eigh(q)
    return phi, vec * np.sqrt(np.maximum(lam, 0.0))


@numba.njit(cache=True)
def _rate_filter(L, ell, sign):
    """:func:`_with_rate`'s (A 3×3, B 3), compiled: the same entries from the same operations."""
    c0 = L**-1.5
    c1 = L**-1.5 * (math.sqrt(3.0) * L)
    A = np.zeros((3, 3))
    A[0, 1] = 1.0
    A[1, 0] = -1.0 / L**2
    A[1, 1] = -2.0 / L
    A[2, 0] = sign * (c0 * A[0, 0] + c1 * A[1, 0]) / ell  # sign (C A₂)/ℓ
    A[2, 1] = sign * (c0 * A[0, 1] + c1 * A[1, 1]) / ell
    A[2, 2] = -1.0 / ell
    B = np.zeros(3)
    B[1] = 1.0
    B[2] = sign * (c0 * 0.0 + c1 * 1.0) / ell  # sign (C B₂)/ℓ
    return A, B


@numba.njit(cache=True)
def _discretise_field(ds, L_u, L_v, L_w, b, phi, S):
    """Φ and S (8×8, block diagonal in the state order u, [v, r], [w, q], p) of all four filters over ``ds`` m, in
    place: the first-order ones in closed form, the two third-order ones by :func:`_van_loan` — the same
    discretisation as :func:`_discretise` of each of :meth:`DrydenField._filters`, in one compiled call."""
    phi[:, :] = 0.0
    S[:, :] = 0.0
    a_u = -1.0 / L_u  # u: A = −1/L_u, B = √(2/L_u)
    a = math.exp(a_u * ds)
    phi[0, 0] = a
    S[0, 0] = math.sqrt(math.sqrt(2.0 / L_u) ** 2 * -math.expm1(2.0 * a_u * ds) / (-2.0 * a_u))
    A, B = _rate_filter(L_v, 3.0 * b / math.pi, 1.0)
    f, s = _van_loan(A, B, ds)
    phi[1:4, 1:4] = f
    S[1:4, 1:4] = s
    A, B = _rate_filter(L_w, 4.0 * b / math.pi, -1.0)
    f, s = _van_loan(A, B, ds)
    phi[4:7, 4:7] = f
    S[4:7, 4:7] = s
    ell_p = 4.0 * b / math.pi  # p: A = −1/ℓ_p, B = b_p
    b_p = math.sqrt(0.8 * math.pi / L_w) * (math.pi * L_w / (4.0 * b)) ** (1.0 / 6.0) / ell_p
    a_p = -1.0 / ell_p
    a = math.exp(a_p * ds)
    phi[7, 7] = a
    S[7, 7] = math.sqrt(b_p**2 * -math.expm1(2.0 * a_p * ds) / (-2.0 * a_p))


@numba.njit(cache=True)
def _advance(phi, S, z, eta, L_v, L_w):
    """(Φ z + S η per block, the unit-σ outputs (u, v, w, p, q, r) of that state): :meth:`DrydenField.step` then
    :meth:`DrydenField.output`, compiled (blocks (0,), (1..3), (4..6), (7,) of the 8×8 Φ and S)."""
    out = np.empty(8)
    for lo, hi in ((0, 1), (1, 4), (4, 7), (7, 8)):
        for i in range(lo, hi):
            acc = 0.0
            for j in range(lo, hi):
                acc += phi[i, j] * z[j]
            acc2 = 0.0
            for j in range(lo, hi):
                acc2 += S[i, j] * eta[j]
            out[i] = acc + acc2
    y = np.empty(6)
    y[0] = out[0]
    y[1] = L_v**-1.5 * out[1] + L_v**-1.5 * (math.sqrt(3.0) * L_v) * out[2]
    y[2] = L_w**-1.5 * out[4] + L_w**-1.5 * (math.sqrt(3.0) * L_w) * out[5]
    y[3] = out[7]
    y[4] = out[6]
    y[5] = out[3]
    return out, y


def _discretise(A: np.ndarray, B: np.ndarray, ds: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ = e^{AΔs}, S with S Sᵀ = Q_d) over ``ds`` m; closed form for a first-order filter,
    Q_d = B²(1 − e^{2AΔs})/(−2A) (expm1: no cancellation at small Δs)."""
    if A.shape[0] == 1:
        a = math.exp(A[0, 0] * ds)
        q = B[0] ** 2 * -math.expm1(2.0 * A[0, 0] * ds) / (-2.0 * A[0, 0])  # 1 − a², without cancellation
        return np.array([[a]]), np.array([[math.sqrt(q)]])
    return _van_loan(np.ascontiguousarray(A), np.ascontiguousarray(B), float(ds))


def _stationary(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """S with S Sᵀ = P∞, A P + P Aᵀ + B Bᵀ = 0."""
    P = scipy.linalg.solve_continuous_lyapunov(A, -np.outer(B, B))
    lam, vec = np.linalg.eigh(0.5 * (P + P.T))
    return vec * np.sqrt(np.clip(lam, 0.0, None))


class DrydenField:
    """The four shaping filters of the low-altitude Dryden model in path length (see the module docstring).

    State: u (1), [v, r] (3), [w, q] (3), p (1); 8 unit normals per step from ``rng`` in that order.
    ``span_m``: b (m).  :meth:`step` advances by ``ds`` m with the scales of height ``h_m``;
    :meth:`output` gives the unit-σ components (u, v, w in mean-wind axes; p, q, r) for σ scaling.
    """

    def __init__(self, span_m: float, rng: np.random.Generator):
        self.span_m = float(span_m)
        self.rng = rng
        self.z = None
        self._key = None
        self._phi = self._S = None

    def _filters(self, L_u: float, L_v: float, L_w: float):
        b = self.span_m
        ell_p = 4.0 * b / math.pi
        a_vr, b_vr = _with_rate(L_v, 3.0 * b / math.pi, +1.0)
        a_wq, b_wq = _with_rate(L_w, 4.0 * b / math.pi, -1.0)
        b_p = math.sqrt(0.8 * math.pi / L_w) * (math.pi * L_w / (4.0 * b)) ** (1.0 / 6.0) / ell_p
        return ((np.array([[-1.0 / L_u]]), np.array([math.sqrt(2.0 / L_u)])), (a_vr, b_vr), (a_wq, b_wq),
                (np.array([[-1.0 / ell_p]]), np.array([b_p])))

    def start(self, L_u: float, L_v: float, L_w: float) -> None:
        """Draw the state from its stationary distribution at the given scale lengths (m)."""
        parts = []
        for A, B in self._filters(L_u, L_v, L_w):
            S = _stationary(A, B)
            parts.append(S @ self.rng.standard_normal(A.shape[0]))
        self.z = np.concatenate(parts)
        self._lengths = (L_u, L_v, L_w)

    def step(self, ds: float, L_u: float, L_v: float, L_w: float) -> None:
        """Advance by ``ds`` m of air path (exact discretisation; the last one is reused if unchanged)."""
        self._step(ds, L_u, L_v, L_w)

    def _step(self, ds: float, L_u: float, L_v: float, L_w: float):
        """:meth:`step`, returning the unit-σ :meth:`output` of the new state (None if ``ds`` ≤ 0: no step).

        One compiled call discretises all four filters (:func:`_discretise_field`, when ``ds`` or a scale
        length changed) and one advances the state (:func:`_advance`); the normals are drawn here as before."""
        if self.z is None:
            self.start(L_u, L_v, L_w)
        if ds <= 0.0:
            return None
        key = (ds, L_u, L_v, L_w)
        if key != self._key:
            if self._phi is None:
                self._phi, self._S = np.zeros((8, 8)), np.zeros((8, 8))
            _discretise_field(float(ds), float(L_u), float(L_v), float(L_w), self.span_m, self._phi, self._S)
            self._key = key
        eta = self.rng.standard_normal(8)
        self.z, y = _advance(self._phi, self._S, self.z, eta, float(L_v), float(L_w))
        self._lengths = (L_u, L_v, L_w)
        return y

    def output(self) -> np.ndarray:
        """Unit-σ (u, v, w, p/σ_w, q/σ_w, r/σ_v) at the current state; multiply by (σ_u, σ_v, σ_w, σ_w, σ_w, σ_v)."""
        L_u, L_v, L_w = self._lengths
        z = self.z
        c_v = _second_order(L_v)[2]
        c_w = _second_order(L_w)[2]
        return np.array([z[0], c_v @ z[1:3], c_w @ z[4:6], z[7], z[6], z[3]])

    def run(self, ds: float, n: int, L_u: float, L_v: float, L_w: float, chunk: int = 1 << 16) -> np.ndarray:
        """(n, 6) :meth:`output` after each of n :meth:`step` s of ``ds`` > 0 m at fixed scale lengths, compiled.

        The same discretisation and the same normals, in the same order, as n calls of ``step`` then
        ``output`` (to round-off: the sums run in another order; tests/world/test_atmosphere.py); the
        normals are drawn ``chunk`` steps at a time.  For long series (the spectra's acceptance test).
        """
        if not (ds > 0.0 and math.isfinite(ds)):
            raise ConfigError(f"DrydenField.run: ds must be a positive number of m, got {ds!r}")
        if self.z is None:
            self.start(L_u, L_v, L_w)
        phi, S = np.zeros((8, 8)), np.zeros((8, 8))
        i = 0
        for A, B in self._filters(L_u, L_v, L_w):
            f, s = _discretise(A, B, ds)
            m = A.shape[0]
            phi[i:i + m, i:i + m], S[i:i + m, i:i + m] = f, s
            i += m
        C = np.zeros((6, 8))
        C[0, 0], C[1, 1:3], C[2, 4:6], C[3, 7], C[4, 6], C[5, 3] = (1.0, _second_order(L_v)[2],
                                                                   _second_order(L_w)[2], 1.0, 1.0, 1.0)
        out = np.empty((int(n), 6))
        z = np.array(self.z, dtype=float)
        for k0 in range(0, int(n), chunk):
            k1 = min(int(n), k0 + chunk)
            _run_filters(phi, S, C, z, self.rng.standard_normal((k1 - k0, 8)), out[k0:k1])
        self.z = z
        self._lengths = (L_u, L_v, L_w)
        return out


@numba.njit(cache=True)
def _run_filters(phi, S, C, z, eta, out):
    """Per row k of ``eta``: z ← Φ z + S η_k, out[k] = C z (z updated in place)."""
    m = z.shape[0]
    znew = np.empty(m)
    for k in range(eta.shape[0]):
        for i in range(m):
            acc = 0.0
            for j in range(m):
                acc += phi[i, j] * z[j]
            for j in range(m):
                acc += S[i, j] * eta[k, j]
            znew[i] = acc
        z[:] = znew
        for i in range(C.shape[0]):
            acc = 0.0
            for j in range(m):
                acc += C[i, j] * z[j]
            out[k, i] = acc


# ------------------------------------------------------------------------ discrete gusts


@dataclass(frozen=True)
class Gust:
    """A discrete 1 − cosine gust (MIL-F-8785C §3.7.4) in the mean-wind axes.

    ``amplitude_mps``: v_m as (u, v, w) in the mean-wind axes (m/s, w down); ``length_m``: d_m, the
    rise distance (m); ``start_m``: air distance at which it begins (m); ``shape``: "ramp" (rise, then
    hold v_m: the standard's form) or "pulse" (rise over d_m, fall back to 0 over the next d_m).
    """

    amplitude_mps: tuple[float, float, float]
    length_m: float
    start_m: float = 0.0
    shape: str = "ramp"

    def __post_init__(self):
        amp = tuple(float(a) for a in np.broadcast_to(np.asarray(self.amplitude_mps, dtype=float), (3,)))
        object.__setattr__(self, "amplitude_mps", amp)
        if not (math.isfinite(self.length_m) and self.length_m > 0.0) or not math.isfinite(self.start_m):
            raise ConfigError(f"gust length must be > 0 m and start finite, got {self.length_m!r}, {self.start_m!r}")
        if self.shape not in ("ramp", "pulse"):
            raise ConfigError(f"gust shape must be 'ramp' or 'pulse', got {self.shape!r}")

    def value(self, s_m: float) -> np.ndarray:
        """The gust (u, v, w) (m/s, mean-wind axes) at air distance ``s_m`` (m)."""
        x = s_m - self.start_m
        d = self.length_m
        if x <= 0.0 or (self.shape == "pulse" and x >= 2.0 * d):
            return np.zeros(3)
        f = 1.0 if (self.shape == "ramp" and x >= d) else 0.5 * (1.0 - math.cos(math.pi * x / d))
        return f * np.asarray(self.amplitude_mps)


# ------------------------------------------------------------------------ the field the truth plant samples


class Atmosphere:
    """Wind along the flight: ``sample(t, x) -> (wind_ned (3,) m/s, angular (3,) rad/s)``; see the module docstring.

    ``wind_20ft_mps``: mean wind W20 at 20 ft AGL (m/s); ``direction_from_deg``: where it blows from
    (°, clockwise from north); ``turbulence_w20_mps``: the W20 that sets the Dryden intensity (m/s;
    None = ``wind_20ft_mps``, 0 = none); ``roughness_m``: z0 of the shear profile (m; None = no shear,
    the mean wind is W20 at every height); ``span_m``: b of the angular turbulence (m, the rotor
    diameter); ``gusts``: :class:`Gust` s; ``terrain``: anything with ``elevation(n, e)`` (m MSL)
    for the height AGL (None: h = −d); ``seed``: of the turbulence's Generator.
    """

    def __init__(self, wind_20ft_mps: float = 0.0, direction_from_deg: float = 0.0, *, turbulence_w20_mps=None,
                 roughness_m: float | None = Z0_CATEGORY_C_M, span_m: float = ROTOR_DIAMETER_M, gusts=(),
                 terrain=None, seed: int = 0):
        self.wind_20ft_mps = float(wind_20ft_mps)
        self.direction_from_deg = float(direction_from_deg)
        self.turbulence_w20_mps = self.wind_20ft_mps if turbulence_w20_mps is None else float(turbulence_w20_mps)
        for name in ("wind_20ft_mps", "direction_from_deg", "turbulence_w20_mps"):
            v = getattr(self, name)
            if not math.isfinite(v) or (name != "direction_from_deg" and v < 0.0):
                raise ConfigError(f"Atmosphere {name} must be finite (and >= 0 for a speed), got {v!r}")
        if roughness_m is not None and not (math.isfinite(roughness_m) and 0.0 < roughness_m < SHEAR_H_MIN_FT * FT_M):
            raise ConfigError(f"roughness_m must be in (0, {SHEAR_H_MIN_FT * FT_M:.3f}) m or None, got {roughness_m!r}")
        if not (math.isfinite(span_m) and span_m > 0.0):
            raise ConfigError(f"span_m must be > 0 m, got {span_m!r}")
        self.roughness_m = roughness_m
        self.span_m = float(span_m)
        self.gusts = tuple(gusts)
        for g in self.gusts:
            if not isinstance(g, Gust):
                raise ConfigError(f"gusts must be Gust objects, got {g!r}")
        self.terrain = terrain
        chi = math.radians(self.direction_from_deg)
        self._axes = np.array([[-math.cos(chi), math.sin(chi), 0.0],  # columns: u (downwind), v (its right), w
                               [-math.sin(chi), -math.cos(chi), 0.0],
                               [0.0, 0.0, 1.0]])
        self.is_calm = self.wind_20ft_mps == 0.0 and self.turbulence_w20_mps == 0.0 and not self.gusts
        self.reset(seed)

    @classmethod
    def calm(cls) -> Atmosphere:
        """Still air: :meth:`sample` returns exact zeros."""
        return cls()

    @classmethod
    def preset(cls, name: str, seed: int = 0, *, direction_from_deg: float | None = None,
               mean_wind_mps: float | None = None, **kwargs) -> Atmosphere:
        """calm | light | moderate | severe: W20 = 0 / 15 / 30 / 45 kt for the mean wind and the turbulence.

        ``mean_wind_mps``: another mean wind at 20 ft (m/s) under the preset's turbulence (the standard
        sets the intensity from W20; a user may fly moderate turbulence in a 5 m/s wind);
        ``direction_from_deg`` None = drawn uniformly in [0, 360) from ``seed`` (a Generator apart from
        the turbulence's); other keywords go to the constructor.
        """
        if name not in W20_KT:
            raise ConfigError(f"atmosphere preset must be one of {', '.join(W20_KT)}, got {name!r}")
        w20 = W20_KT[name] * KNOT_MPS
        mean = w20 if mean_wind_mps is None else float(mean_wind_mps)
        if mean == 0.0 and w20 == 0.0:
            return cls(seed=seed, **kwargs)
        if direction_from_deg is None:
            direction_from_deg = float(np.random.default_rng([int(seed), 1]).uniform(0.0, 360.0))
        return cls(mean, direction_from_deg, turbulence_w20_mps=w20, seed=seed, **kwargs)

    def reset(self, seed: int | None = None) -> None:
        """Back to the start of the flight: a fresh Generator (``seed``, None = the last one), s = 0."""
        if seed is not None:
            self.seed = int(seed)
        self._field = DrydenField(self.span_m, np.random.default_rng(self.seed))
        self._t = None
        self._airspeed = 0.0
        self.distance_m = 0.0
        """Air distance flown since the reset (m)."""

    def height_agl(self, x) -> float:
        """Height above ground (m) of state ``x`` (12,)."""
        h = -float(x[11])
        if self.terrain is not None:
            h -= elevation_at(self.terrain, x[9], x[10])  # compiled on a LocalTerrain
        return h

    def mean_wind_ned(self, h_m: float) -> np.ndarray:
        """The sheared mean wind (m/s, NED) at ``h_m`` m AGL."""
        if self.wind_20ft_mps == 0.0:
            return np.zeros(3)
        w = self.wind_20ft_mps if self.roughness_m is None else shear_speed(self.wind_20ft_mps, h_m, self.roughness_m)
        return w * self._axes[:, 0]

    def turbulence_along(self, ds_m: float, n: int, h_m: float) -> np.ndarray:
        """(n, 6) turbulence (u_g, v_g, w_g m/s in mean-wind axes; p_g, q_g, r_g rad/s) over n steps of ``ds_m`` m
        at a constant height ``h_m`` m AGL, advancing the field (the same filters and normals as :meth:`sample`,
        compiled: :meth:`DrydenField.run`)."""
        sig_u, sig_v, sig_w, L_u, L_v, L_w = dryden_low_altitude(h_m, self.turbulence_w20_mps)
        scale = np.array([sig_u, sig_v, sig_w, sig_w, sig_w, sig_v])
        return self._field.run(ds_m, n, L_u, L_v, L_w) * scale

    def sample(self, t: float, x) -> tuple[np.ndarray, np.ndarray]:
        """(wind (3,) m/s NED, angular gust rates (p_g, q_g, r_g) (3,) rad/s body) at time ``t`` s and state ``x``.

        Advances the frozen field by the air distance flown since the previous sample (at that
        sample's airspeed); call once per control period with increasing ``t``.
        """
        if self.is_calm:
            return np.zeros(3), np.zeros(3)
        x = np.asarray(x, dtype=float)
        h = self.height_agl(x)
        if self._t is not None:
            dt = float(t) - self._t
            if dt < 0.0:
                raise ConfigError(f"Atmosphere.sample: time went back from {self._t} s to {t} s; reset() first")
            self.distance_m += self._airspeed * dt
        else:
            dt = 0.0
        self._t = float(t)
        mean = self.mean_wind_ned(h)
        wind = mean.copy()
        angular = np.zeros(3)
        if self.turbulence_w20_mps > 0.0:
            sig_u, sig_v, sig_w, L_u, L_v, L_w = dryden_low_altitude(h, self.turbulence_w20_mps)
            y = self._field._step(self._airspeed * dt, L_u, L_v, L_w)
            if y is None:
                y = self._field.output()
            o = y * np.array([sig_u, sig_v, sig_w, sig_w, sig_w, sig_v])
            wind += self._axes @ o[:3]
            angular = o[3:].copy()
        for g in self.gusts:
            wind += self._axes @ g.value(self.distance_m)
        self._airspeed = _airspeed(x, mean)
        return wind, angular


@numba.njit(cache=True)
def _airspeed(x, mean):
    """‖R_bn V − W_mean‖ (m/s) of state x (Euler 3-2-1) in the mean wind ``mean`` (3,), compiled."""
    v = ground_velocity(x)
    d0, d1, d2 = v[0] - mean[0], v[1] - mean[1], v[2] - mean[2]
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


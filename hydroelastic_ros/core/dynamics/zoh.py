r"""
Exact zero-order-hold transition of damped modal oscillators.

Each wet elastic mode obeys (doc/design.md §4)

.. math:: \ddot q + 2\zeta\omega\dot q + \omega^2 q = u,

with the generalized force ``u`` held constant over a step of length ``T``. With state
``x = [q, q̇]`` the exact discrete map is ``x[k+1] = Φ x[k] + Γ u[k]`` with ``Φ = exp(A T)``
and ``Γ = ∫₀ᵀ exp(A s) ds · [0, 1]ᵀ``. This is what ``scipy.signal.cont2discrete(...,
method='zoh')`` computes numerically; here it is evaluated in closed form, vectorised over
modes, and arranged so that no branch loses accuracy near critical damping (ζ → 1) or for
a small ``ω T``. Because ``Φ = exp(A T)`` exactly, the map is unconditionally stable: its
eigenvalues are ``exp(λ T)`` with ``Re λ ≤ 0`` for every ``T`` (an explicit Runge–Kutta
scheme is stable only for ``|ω T| ≤ 2.83``).

Notation used below (all dimensionless): ``r = ω T``, ``a = ζ r``, ``E = exp(-a)`` and
``x = (1 - ζ²) r²``. The natural functions of the problem are entire in ``x``:

* ``C(x) = cos √x``  (``cosh √-x`` for ``x < 0``),
* ``S(x) = sin √x / √x``  (``sinh √-x / √-x`` for ``x < 0``; ``S(0) = 1``),

and in terms of them (doc/design.md §7, "Exact zero-order hold"; for ζ < 1, ``√x = ω_d T``)

.. math::

    Φ = E \begin{bmatrix} C + a S & T S \\ -ω r S & C - a S \end{bmatrix}, \qquad
    Γ = \begin{bmatrix} (1 - Φ_{11})/ω^2 \\ E\,T S \end{bmatrix}.

``1 - Φ₁₁`` is evaluated without cancellation (see :func:`zoh_transition`).
"""
from __future__ import annotations

from fractions import Fraction
import math

import numpy as np

__all__ = ['zoh_transition', 'ModalZOH']

# Number of series terms; every series below is used only where its terms fall at least
# as fast as 4^k/(2k+1)! or k/(k+1)!, so 24 terms reach double precision with margin.
_NTERMS = 24


def _as_modes(omega, zeta) -> tuple[np.ndarray, np.ndarray]:
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    z = np.atleast_1d(np.asarray(zeta, dtype=float))
    if w.ndim != 1:
        raise ValueError(f'omega must be a 1-D array of natural frequencies (rad/s), '
                         f'got shape {w.shape}')
    if z.ndim != 1:
        raise ValueError(f'zeta must be a 1-D array of damping ratios, got shape {z.shape}')
    if z.shape != w.shape:
        raise ValueError(f'zeta must have the shape of omega {w.shape}, got {z.shape}')
    if not np.all(np.isfinite(w)) or np.any(w <= 0.0):
        raise ValueError(f'omega must be finite and > 0 rad/s, got {w.tolist()}')
    if not np.all(np.isfinite(z)) or np.any(z < 0.0):
        raise ValueError(f'zeta must be finite and >= 0, got {z.tolist()}')
    return w, z


def _as_dt(dt) -> float:
    try:
        t = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f'dt must be a positive finite time step in s, got {dt!r}') from None
    if not math.isfinite(t) or t <= 0.0:
        raise ValueError(f'dt must be a positive finite time step in s, got {t}')
    return t


def _sin_over(b: np.ndarray) -> np.ndarray:
    """``sin(b)/b`` with the limit 1 at ``b = 0`` (``sin`` is relatively accurate)."""
    out = np.ones_like(b)
    nz = b != 0.0
    out[nz] = np.sin(b[nz]) / b[nz]
    return out


def _h(y: np.ndarray) -> np.ndarray:
    """``h(y) = (1 - exp(-y))/y`` for ``y >= 0`` (limit 1), accurate through ``expm1``."""
    out = np.ones_like(y)
    nz = y != 0.0
    out[nz] = -np.expm1(-y[nz]) / y[nz]
    return out


def _g(a: np.ndarray) -> np.ndarray:
    """``g(a) = 1 - (1 + a) exp(-a) = Σ_{n≥2} (-1)^n (n-1) a^n / n!`` (≈ a²/2), a ≥ 0."""
    out = np.empty_like(a)
    small = a < 1.0
    s = a[small]
    term = s * s / 2.0              # a^n/n! for n = 2
    acc = term.copy()               # n = 2 term, coefficient (n - 1) = 1
    for n in range(3, _NTERMS + 3):
        term = term * s / n
        acc += (-1.0) ** n * (n - 1) * term
    out[small] = acc
    big = ~small
    out[big] = -np.expm1(-a[big]) - a[big] * np.exp(-a[big])
    return out


def _one_minus_s(x: np.ndarray) -> np.ndarray:
    """``1 - S(x) = Σ_{k≥1} (-1)^{k+1} x^k/(2k+1)!`` for ``|x| < 4`` (≈ x/6)."""
    term = np.ones_like(x)          # x^k/(2k+1)! at k = 0
    acc = np.zeros_like(x)
    for k in range(1, _NTERMS + 1):
        term = term * x / ((2 * k) * (2 * k + 1))
        acc += (-1.0) ** (k + 1) * term
    return acc


def zoh_transition(omega, zeta, dt) -> tuple[np.ndarray, np.ndarray]:
    """
    Exact zero-order-hold discretisation of ``q̈ + 2ζω q̇ + ω² q = u``, per mode.

    Parameters
    ----------
    omega : array_like, shape (n,)
        Undamped natural frequencies ω (rad/s), each > 0.
    zeta : array_like, shape (n,)
        Damping ratios ζ ≥ 0: undamped (0), underdamped, critically damped (1) and
        overdamped (> 1) are all handled in closed form.
    dt : float
        Hold interval T (s), > 0.

    Returns
    -------
    Phi : ndarray, shape (n, 2, 2)
        State transition ``exp(A T)`` for state ``[q, q̇]``, ``A = [[0, 1], [-ω², -2ζω]]``.
    Gamma : ndarray, shape (n, 2)
        Input vector ``∫₀ᵀ exp(A s) ds [0, 1]ᵀ``, so ``x⁺ = Φ x + Γ u``.

    Notes
    -----
    With ``r = ωT``, ``a = ζr``, ``E = e^{-a}``, ``b = r√|1-ζ²|``:

    * ζ ≤ 1: ``E C = E cos b``, ``E S = E sin(b)/b``.
    * ζ > 1: with the slow and fast pole magnitudes ``p₁ = a - b = r²/(a + b)`` and
      ``p₂ = a + b`` (both times ``T``), ``E C = e^{-p₁}(1 + e^{-2b})/2`` and
      ``E S = e^{-p₁} h(2b)``, ``h(y) = (1 - e^{-y})/y``; no ``sinh`` overflow and no
      cancellation as ``b → 0``.

    ``Γ₁ = (1 - Φ₁₁)/ω²`` would cancel catastrophically for small ``r``; instead

    * ζ² ≤ 2: ``ω²Γ₁ = g(a) + a E (1 - S(x)) + E (x/2) S(x/4)²`` with
      ``g(a) = 1 - (1 + a)e^{-a}`` (from ``1 - C = (x/2) S(x/4)²``); for ζ ≤ 1 all
      three terms are ≥ 0, and for 1 < ζ² ≤ 2 the cancellation factor is at most
      ``2ζ² - 1 ≤ 3``;
    * ζ² > 2: ``Γ₁ = T² (h(p₁) - h(p₂))/(p₂ - p₁)``, a divided difference of ``h``,
      summed as ``Σ_{k≥1} (-1)^{k+1} P_k/(k+1)!`` with ``P_k = (p₂^k - p₁^k)/(p₂ - p₁)``
      when ``p₂ < 1``.

    Series are truncated where their terms are below double-precision rounding.

    """
    w, z = _as_modes(omega, zeta)
    T = _as_dt(dt)
    n = w.size
    r = w * T
    a = z * r
    x = (1.0 - z) * (1.0 + z) * r * r
    EC = np.empty(n)
    ES = np.empty(n)
    g1 = np.empty(n)               # ω² Γ₁ (ζ² ≤ 2) or Γ₁/T² (ζ² > 2), see below

    under = z <= 1.0
    if np.any(under):
        b = np.sqrt(x[under])
        E = np.exp(-a[under])
        EC[under] = E * np.cos(b)
        ES[under] = E * _sin_over(b)
    over = ~under
    if np.any(over):
        b = r[over] * np.sqrt((z[over] - 1.0) * (z[over] + 1.0))
        p1 = r[over] ** 2 / (a[over] + b)
        e1 = np.exp(-p1)
        EC[over] = e1 * 0.5 * (1.0 + np.exp(-2.0 * b))
        ES[over] = e1 * _h(2.0 * b)

    # ---- Γ₁, branch ζ² ≤ 2: ω²Γ₁ = g(a) + a E (1 - S(x)) + E (x/2) S(x/4)²
    near = z * z <= 2.0
    if np.any(near):
        an, xn = a[near], x[near]
        E = np.exp(-an)
        small = np.abs(xn) < 4.0
        e1ms = np.empty_like(an)                     # E (1 - S(x))
        e1ms[small] = E[small] * _one_minus_s(xn[small])
        e1ms[~small] = E[~small] - ES[near][~small]
        # E S(x/4)²: underdamped (sin(b/2)/(b/2))² E; overdamped (e^{-p₁/2} h(b))²
        es4 = np.empty_like(an)
        un = xn >= 0.0
        bh = 0.5 * np.sqrt(xn[un])
        es4[un] = E[un] * _sin_over(bh) ** 2
        ov = ~un
        if np.any(ov):
            rb = r[near][ov]
            b = np.sqrt(-xn[ov])
            p1 = rb * rb / (an[ov] + b)
            es4[ov] = (np.exp(-0.5 * p1) * _h(b)) ** 2
        g1[near] = _g(an) + an * e1ms + 0.5 * xn * es4
    # ---- Γ₁, branch ζ² > 2: Γ₁/T² = (h(p₁) - h(p₂))/(p₂ - p₁)
    far = ~near
    if np.any(far):
        rf, af = r[far], a[far]
        b = rf * np.sqrt((z[far] - 1.0) * (z[far] + 1.0))
        p1 = rf * rf / (af + b)
        p2 = af + b
        dd = np.empty_like(af)
        sm = p2 < 1.0
        if np.any(sm):
            q1, q2 = p1[sm], p2[sm]
            Pk = np.ones_like(q1)                    # P_1
            q1k = q1.copy()                          # p1^k for k = 1
            fact = 2.0                               # (k+1)! for k = 1
            acc = Pk / fact
            for k in range(2, _NTERMS + 2):
                Pk = q2 * Pk + q1k
                q1k = q1k * q1
                fact *= k + 1
                acc += (-1.0) ** (k + 1) * Pk / fact
            dd[sm] = acc
        lg = ~sm
        dd[lg] = (_h(p1[lg]) - _h(p2[lg])) / (p2[lg] - p1[lg])
        g1[far] = dd

    Phi = np.empty((n, 2, 2))
    Phi[:, 0, 0] = EC + a * ES
    Phi[:, 0, 1] = T * ES
    Phi[:, 1, 0] = -w * r * ES
    Phi[:, 1, 1] = EC - a * ES
    Gamma = np.empty((n, 2))
    Gamma[:, 0] = np.where(near, g1 / (w * w), g1 * T * T)
    Gamma[:, 1] = T * ES
    return Phi, Gamma


class ModalZOH:
    r"""
    Exact ZOH stepper for a fixed set of modes and a fixed step ``dt``.

    ``Φ`` and ``Γ`` (:func:`zoh_transition`) are computed once. A step is applied in
    increment form,

    .. math::

        q^+ = q + \big[(Φ_{11} - 1)\, q + Φ_{12}\, \dot q + Γ_1 u\big], \qquad
        \dot q^+ = \dot q + \big[Φ_{21}\, q + (Φ_{22} - 1)\, \dot q + Γ_2 u\big],

    with the diagonal increments taken from the exact identities ``Φ - I = A ∫₀ᵀ e^{As} ds``:
    ``Φ₁₁ - 1 = -ω² Γ₁`` and ``Φ₂₂ - 1 = -(ω² Γ₁ + 2ζω Γ₂)``, both free of cancellation.
    Stored as ``Φ₁₁`` itself (spacing 1.1e-16 near 1), the diagonal would carry a relative
    determinant error up to ~1e-16 per step, i.e. a secular drift of the undamped energy of
    ~1e-10 over 10⁶ steps; the increment form brings the determinant error down to
    ~1e-16 (ωT)², leaving only the random walk of rounding (~1e-16 √N).

    Parameters
    ----------
    omega, zeta : array_like, shape (n,)
        Natural frequencies (rad/s, > 0) and damping ratios (≥ 0).
    dt : float
        Step (s), > 0.

    Attributes
    ----------
    Phi : ndarray, shape (n, 2, 2)
    Gamma : ndarray, shape (n, 2)
        As returned by :func:`zoh_transition` (read-only). The applied ``Φ₁₂``, ``Φ₂₁`` may
        differ from ``Phi`` by a few ulp (see ``_match_determinant``).

    """

    __slots__ = ('omega', 'zeta', 'dt', 'n', 'Phi', 'Gamma', '_d11', '_p12', '_p21', '_d22',
                 '_g1', '_g2', '_tmp')

    def __init__(self, omega, zeta, dt) -> None:
        w, z = _as_modes(omega, zeta)
        self.dt = _as_dt(dt)
        self.omega = w.copy()
        self.zeta = z.copy()
        self.n = w.size
        self.Phi, self.Gamma = zoh_transition(w, z, self.dt)
        for arr in (self.omega, self.zeta, self.Phi, self.Gamma):
            arr.setflags(write=False)
        g1 = np.ascontiguousarray(self.Gamma[:, 0])
        g2 = np.ascontiguousarray(self.Gamma[:, 1])
        self._g1, self._g2 = g1, g2
        self._d11 = -(w * w) * g1
        self._d22 = -((w * w) * g1 + 2.0 * z * w * g2)
        # copies (a single mode's column would otherwise be a read-only view of Phi)
        self._p12 = np.array(self.Phi[:, 0, 1], dtype=float)
        self._p21 = np.array(self.Phi[:, 1, 0], dtype=float)
        self._match_determinant()
        self._tmp = np.empty(self.n)

    def _match_determinant(self) -> None:
        """
        Retouch ``Φ₁₂`` and ``Φ₂₁`` by a few ulp to match the determinant of the applied map.

        The determinant then equals ``exp(-2ζωT)`` (Liouville; exactly 1 when undamped) to
        ~1e-18.

        For ``ωT`` near or above 1 the rounding of the stored coefficients leaves a
        determinant error of order 1e-16, i.e. a secular drift of the undamped energy of that
        size per step (1e-10 over 10⁶ steps). The exact (rational) determinant of the stored
        coefficients is matched by trying ``Φ₂₁`` within ±16 ulp and, for each, the ``Φ₁₂``
        that best solves ``(1 + d₁₁)(1 + d₂₂) - Φ₁₂Φ₂₁ = det``. A retouch larger than 64 ulp
        is never applied, so the map stays within ~1e-14 relative of :func:`zoh_transition`.
        """
        a2 = 2.0 * self.zeta * self.omega * self.dt
        for k in range(self.n):
            p21_0 = float(self._p21[k])
            p12_0 = float(self._p12[k])
            if p21_0 == 0.0:
                continue
            target = Fraction(1) if a2[k] == 0.0 else Fraction(math.exp(-a2[k]))
            diag = (1 + Fraction(float(self._d11[k]))) * (1 + Fraction(float(self._d22[k])))
            rhs = diag - target
            best = abs(diag - Fraction(p12_0) * Fraction(p21_0) - target)
            choice = (p12_0, p21_0)
            ulp21 = math.ulp(p21_0)
            for j in range(-16, 17):
                p21 = p21_0 + j * ulp21
                p12 = float(rhs / Fraction(p21))
                if abs(p12 - p12_0) > 64.0 * math.ulp(p12_0):
                    continue
                res = abs(diag - Fraction(p12) * Fraction(p21) - target)
                if res < best:
                    best, choice = res, (p12, p21)
            self._p12[k], self._p21[k] = choice

    def step(self, q, qd, u, out=None) -> tuple[np.ndarray, np.ndarray]:
        """
        Advance all modes by one hold interval.

        No validation here (it runs at 1 kHz).

        Parameters
        ----------
        q, qd : ndarray of float, shape (n,)
            Modal coordinates and rates at the start of the step.
        u : ndarray of float, shape (n,), or float
            Generalized modal forces held over the step (``ψₖᵀ f``).
        out : tuple of two ndarray, shape (n,), optional
            Destination ``(q_new, qd_new)``; must not alias ``q`` or ``qd``. Without it two
            new arrays are returned.

        Returns
        -------
        q_new, qd_new : ndarray, shape (n,)

        """
        if out is None:
            qn = np.empty(self.n)
            qdn = np.empty(self.n)
        else:
            qn, qdn = out
        t = self._tmp
        np.multiply(self._d11, q, out=qn)
        np.multiply(self._p12, qd, out=t)
        qn += t
        np.multiply(self._g1, u, out=t)
        qn += t
        qn += q
        np.multiply(self._p21, q, out=qdn)
        np.multiply(self._d22, qd, out=t)
        qdn += t
        np.multiply(self._g2, u, out=t)
        qdn += t
        qdn += qd
        return qn, qdn

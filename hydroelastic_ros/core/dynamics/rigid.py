r"""
Six-DOF rigid body with added mass inside the mass matrix (Fossen's form).

Equations of motion (doc/design.md §4; Fossen 2011, *Handbook of Marine Craft Hydrodynamics and
Motion Control*, eqs. 6.43, 6.51):

.. math::

    (M_{RB} + M_A)\,\dot\nu + C_{RB}(\nu)\nu + C_A(\nu)\nu + D(\nu)\nu + g(q) = \tau,
    \qquad \dot p = R(q)\,\nu_1, \qquad \dot q = \tfrac12\, q \otimes (\nu_2, 0).

Conventions (dofs.py, doc/design.md §2): position ``p`` in ``world`` (ENU, z up); unit quaternion
``q = [x, y, z, w]`` (ROS order) rotating ``base_link`` vectors into ``world``; body velocity
``ν = [u, v, w, p, q, r] = [ν₁, ν₂]`` in ``base_link`` (FLU) whose origin is the structural
centre of mass, so ``M_RB = diag(m I₃, I_g)``. ``M_A`` is the 6×6 added mass about that
origin, in the order of ``dofs.RIGID_DOFS``.

For any symmetric 6×6 ``M = [[M₁₁, M₁₂], [M₂₁, M₂₂]]`` the skew-symmetric Coriolis–centripetal
matrix is (doc/design.md §7, "Rigid body with added mass")

.. math::

    C(\nu) = \begin{bmatrix} 0 & -S(M_{11}\nu_1 + M_{12}\nu_2) \\
               -S(M_{11}\nu_1 + M_{12}\nu_2) & -S(M_{21}\nu_1 + M_{22}\nu_2) \end{bmatrix},

with ``S(a) b = a × b``; applied to ``ν`` it gives ``C(ν)ν = [ν₂ × h₁, ν₁ × h₁ + ν₂ × h₂]``
where ``h = M ν`` is the generalized momentum. ``C_RB`` is this with ``M_RB`` (Fossen eq. 6.43
with ``r_g = 0``), ``C_A`` with ``M_A`` (eq. 6.51). Because ``νᵀC(ν)ν = 0`` neither does work,
and with ``D = 0``, ``g = 0``, ``τ = 0`` the kinetic energy ``½ νᵀ(M_RB + M_A)ν`` is conserved.

Hot path: :func:`rkmk4_step` and :func:`accelerations` evaluate the right-hand side in plain
Python floats (no numpy temporaries or scipy calls in the loop) using data cached on the
model at construction, including the solve operator ``M⁻¹`` of the constant ``M_RB + M_A``,
built once from its Cholesky factor.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
import sys

import numpy as np
from scipy.linalg import cho_factor, cho_solve

__all__ = ['RigidBodyModel', 'mass_matrix', 'coriolis_rb', 'coriolis_added', 'damping',
           'restoring', 'kinematics', 'accelerations', 'rkmk4_step', 'kinetic_energy',
           'munk_moment', 'skew']

STANDARD_GRAVITY = 9.80665


def skew(a) -> np.ndarray:
    """Cross-product matrix ``S(a)`` with ``S(a) b = a × b`` (3×3, skew-symmetric)."""
    a0, a1, a2 = (float(c) for c in a)
    return np.array([[0.0, -a2, a1], [a2, 0.0, -a0], [-a1, a0, 0.0]])


def _m2c(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Skew-symmetric Coriolis–centripetal matrix of the symmetric 6×6 inertia ``M``."""
    h = M @ nu
    S1 = skew(h[:3])
    C = np.zeros((6, 6))
    C[:3, 3:] = -S1
    C[3:, :3] = -S1
    C[3:, 3:] = -skew(h[3:])
    return C


def _matrix(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f'{name} must have shape {shape}, got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} must be finite, got {arr.tolist()}')
    return arr


def _symmetric(name: str, arr: np.ndarray) -> np.ndarray:
    scale = max(np.abs(arr).max(), np.finfo(float).tiny)
    asym = np.abs(arr - arr.T).max() / scale
    if asym > 1e-9:
        raise ValueError(f'{name} must be symmetric (relative asymmetry <= 1e-9), got '
                         f'{asym:.3e}')
    return 0.5 * (arr + arr.T)


def _scalar(name: str, value, lo: float, strict: bool) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a real number, got {value!r}') from None
    if not math.isfinite(x) or x < lo or (strict and x == lo):
        rel = '>' if strict else '>='
        raise ValueError(f'{name} must be finite and {rel} {lo}, got {x}')
    return x


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, kw_only=True, eq=False)
class RigidBodyModel:
    """
    Inertia, damping and hydrostatics of the rigid body, validated at construction.

    Parameters
    ----------
    mass : float
        Structural mass m (kg), > 0.
    inertia : array_like, shape (3, 3)
        Structural inertia tensor ``I_g`` about the centre of mass (kg m², symmetric
        positive definite); with ``r_g = 0`` that is the origin.
    added_mass : array_like, shape (6, 6)
        ``M_A`` about the origin, order ``dofs.RIGID_DOFS`` (kg, kg m, kg m²), symmetric.
    displaced_mass : float
        Mass of the wetted volume ``ρV`` (kg), ≥ 0; buoyancy ``ρV g`` acts at ``r_b``.
    r_b : array_like, shape (3,), optional
        Centre of buoyancy in ``base_link`` (m). Default the origin.
    r_g : array_like, shape (3,), optional
        Centre of gravity in ``base_link`` (m). Default the origin (then ``M_RB`` is
        ``diag(m I₃, I_g)`` and every result is bit-identical to a model without it).
        Otherwise ``M_RB = [[m I, −m S(r_g)], [m S(r_g), I_g − m S(r_g)²]]`` (Fossen 2021,
        eq. 3.44) and the weight acts at ``r_g``.
    linear_damping : array_like, shape (6, 6), optional
        ``D_l`` (default 0). Potential flow has none.
    quadratic_damping : array_like, shape (6,), optional
        ``d ≥ 0`` with ``D_q(ν) = diag(|ν|) diag(d)`` (default 0).
    gravity : float, optional
        ``g`` (m/s²), ≥ 0, default 9.80665; 0 disables gravity *and* buoyancy.

    Attributes
    ----------
    M : ndarray, shape (6, 6)
        ``M_RB + M_A`` (symmetric positive definite, read-only).
    M_rb : ndarray, shape (6, 6)
        ``diag(m I₃, I_g)``.

    Raises
    ------
    ValueError
        On a wrong shape, a non-finite entry, an asymmetric inertia or added mass, or a
        total mass matrix that is not positive definite.

    """

    mass: float
    inertia: np.ndarray
    added_mass: np.ndarray
    displaced_mass: float
    r_b: np.ndarray = None
    r_g: np.ndarray = None
    linear_damping: np.ndarray = None
    quadratic_damping: np.ndarray = None
    gravity: float = STANDARD_GRAVITY
    M: np.ndarray = field(init=False, repr=False)
    M_rb: np.ndarray = field(init=False, repr=False)
    _fast: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        m = _scalar('mass', self.mass, 0.0, strict=True)
        Ig = _symmetric('inertia', _matrix('inertia', self.inertia, (3, 3)))
        eig = np.linalg.eigvalsh(Ig)
        if eig.min() <= 0.0:
            raise ValueError(f'inertia must be positive definite, got eigenvalues {eig.tolist()}')
        A = _symmetric('added_mass', _matrix('added_mass', self.added_mass, (6, 6)))
        rho_v = _scalar('displaced_mass', self.displaced_mass, 0.0, strict=False)
        g = _scalar('gravity', self.gravity, 0.0, strict=False)
        rb = np.zeros(3) if self.r_b is None else _matrix('r_b', self.r_b, (3,))
        rg = np.zeros(3) if self.r_g is None else _matrix('r_g', self.r_g, (3,))
        Dl = (np.zeros((6, 6)) if self.linear_damping is None
              else _matrix('linear_damping', self.linear_damping, (6, 6)))
        dq = (np.zeros(6) if self.quadratic_damping is None
              else _matrix('quadratic_damping', self.quadratic_damping, (6,)))
        if np.any(dq < 0.0):
            raise ValueError(f'quadratic_damping must be >= 0, got {dq.tolist()}')
        Mrb = np.zeros((6, 6))
        Mrb[:3, :3] = m * np.eye(3)
        Mrb[3:, 3:] = Ig
        if np.any(rg):
            # Fossen 2021 eq. 3.44: the rigid-body inertia about an origin off the cg
            S = skew(rg)
            Mrb[:3, 3:] = -m * S
            Mrb[3:, :3] = m * S
            Mrb[3:, 3:] = Ig - m * (S @ S)
        M = Mrb + A
        try:
            c, low = cho_factor(M, lower=True)
        except np.linalg.LinAlgError:
            raise ValueError('mass matrix M_RB + M_A must be positive definite, got '
                             f'eigenvalues {np.linalg.eigvalsh(M).tolist()}') from None
        Minv = cho_solve((c, low), np.eye(6))
        Minv = 0.5 * (Minv + Minv.T)
        for name, val in (('mass', m), ('inertia', _readonly(Ig)), ('added_mass', _readonly(A)),
                          ('displaced_mass', rho_v), ('gravity', g), ('r_b', _readonly(rb)),
                          ('r_g', _readonly(rg)),
                          ('linear_damping', _readonly(Dl)),
                          ('quadratic_damping', _readonly(dq)), ('M', _readonly(M)),
                          ('M_rb', _readonly(Mrb))):
            set_(self, name, val)
        set_(self, '_fast', (
            tuple(M.ravel().tolist()),
            tuple(Minv.ravel().tolist()),
            tuple(Dl.ravel().tolist()) if np.any(Dl) else None,
            tuple(dq.tolist()) if np.any(dq) else None,
            m * g,                 # weight W
            rho_v * g,             # buoyancy B
            tuple(rb.tolist()),
            tuple(rg.tolist()) if np.any(rg) else None,
        ))


# ---------------------------------------------------------------------------------------
# matrix-level API (numpy, for analysis and tests)

def _vec(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f'{name} must have shape ({n},), got {arr.shape}')
    return arr


def mass_matrix(model: RigidBodyModel) -> np.ndarray:
    """``M = M_RB + M_A`` (6×6), ``M_RB = diag(m I₃, I_g)`` about the centre of mass."""
    return model.M.copy()


def coriolis_rb(model: RigidBodyModel, nu) -> np.ndarray:
    r"""
    Rigid-body Coriolis–centripetal matrix, Fossen (2011) eq. 6.43 with ``r_g = 0``.

    .. math:: C_{RB}(\nu) = \begin{bmatrix} 0 & -m S(\nu_1) \\ -m S(\nu_1) &
              -S(I_g \nu_2) \end{bmatrix}

    Skew-symmetric for every ``ν`` (shape (6,)).
    """
    return _m2c(model.M_rb, _vec('nu', nu, 6))


def coriolis_added(model: RigidBodyModel, nu) -> np.ndarray:
    r"""
    Added-mass Coriolis–centripetal matrix, Fossen (2011) eq. 6.51.

    .. math:: C_A(\nu) = \begin{bmatrix} 0 & -S(A_{11}\nu_1 + A_{12}\nu_2) \\
              -S(A_{11}\nu_1 + A_{12}\nu_2) & -S(A_{21}\nu_1 + A_{22}\nu_2) \end{bmatrix}

    Skew-symmetric; it carries the Munk moment (:func:`munk_moment`).
    """
    return _m2c(model.added_mass, _vec('nu', nu, 6))


def damping(model: RigidBodyModel, nu) -> np.ndarray:
    """``D(ν) = D_l + diag(|ν|) diag(d)`` (6×6)."""
    nu = _vec('nu', nu, 6)
    return model.linear_damping + np.diag(np.abs(nu) * model.quadratic_damping)


def _body_up(qx: float, qy: float, qz: float, qw: float) -> tuple[float, float, float]:
    """World up ``e_z`` in body axes, ``Rᵀ e_z`` (third row of R), for any non-zero q."""
    s = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw)
    return (s * (qx * qz - qy * qw), s * (qy * qz + qx * qw), 1.0 - s * (qx * qx + qy * qy))


def restoring(model: RigidBodyModel, q) -> np.ndarray:
    r"""
    Generalized restoring force ``g(q)`` (left-hand side, about the origin).

    With ``k = Rᵀ e_z`` the world vertical in body axes, weight ``W = m g`` at the centre of
    gravity ``r_g`` and buoyancy ``B = ρV g`` at ``r_b``:

    .. math:: g(q) = -\begin{bmatrix} (B - W)\,k \\ (B\, r_b - W\, r_g)\times k
              \end{bmatrix}.

    For a pure pitch θ and ``r_b = (0, 0, z_b)`` the moment part is ``+B z_b sin θ``, i.e. a
    restoring moment ``-B z_b sin θ`` on the right-hand side.
    """
    qx, qy, qz, qw = _vec('q', q, 4).tolist()
    if qx * qx + qy * qy + qz * qz + qw * qw == 0.0:
        raise ValueError('q must be a non-zero quaternion [x, y, z, w], got all zeros')
    k = np.array(_body_up(qx, qy, qz, qw))
    W, B = model._fast[4], model._fast[5]
    moment = B * np.cross(model.r_b, k) - W * np.cross(model.r_g, k)
    return -np.concatenate([(B - W) * k, moment])


def kinematics(q, nu) -> tuple[np.ndarray, np.ndarray]:
    """
    ``ṗ = R(q) ν₁`` (world) and ``q̇ = ½ q ⊗ (ν₂, 0)`` in ``[x, y, z, w]`` order.

    ``R(q)`` is evaluated as ``R(q/|q|)`` so the position rate is a true rotation of ``ν₁``.
    """
    qx, qy, qz, qw = _vec('q', q, 4).tolist()
    pd, qd = _kin(qx, qy, qz, qw, *_vec('nu', nu, 6).tolist())
    return np.array(pd), np.array(qd)


def _pos_rate(qx, qy, qz, qw, u, v, w):
    """``ṗ = R(q/|q|) ν₁`` in floats (the C stepper transcribes this expression by expression)."""
    s = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw)
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    xw, yw, zw = qx * qw, qy * qw, qz * qw
    return ((1.0 - s * (yy + zz)) * u + s * (xy - zw) * v + s * (xz + yw) * w,
            s * (xy + zw) * u + (1.0 - s * (xx + zz)) * v + s * (yz - xw) * w,
            s * (xz - yw) * u + s * (yz + xw) * v + (1.0 - s * (xx + yy)) * w)


def _kin(qx, qy, qz, qw, u, v, w, p, q, r):
    pd = _pos_rate(qx, qy, qz, qw, u, v, w)
    qd = (0.5 * (qw * p + qy * r - qz * q),
          0.5 * (qw * q + qz * p - qx * r),
          0.5 * (qw * r + qx * q - qy * p),
          -0.5 * (qx * p + qy * q + qz * r))
    return pd, qd


def _nu_dot(fast, qx, qy, qz, qw, u, v, w, p, q, r, tau):
    """ν̇ = M⁻¹ (τ - C(ν)ν - D(ν)ν - g(q)) in floats; C for M = M_RB + M_A (C linear in M)."""
    M, Mi, Dl, dq, W, B, rb, rg = fast
    h0 = M[0] * u + M[1] * v + M[2] * w + M[3] * p + M[4] * q + M[5] * r
    h1 = M[6] * u + M[7] * v + M[8] * w + M[9] * p + M[10] * q + M[11] * r
    h2 = M[12] * u + M[13] * v + M[14] * w + M[15] * p + M[16] * q + M[17] * r
    h3 = M[18] * u + M[19] * v + M[20] * w + M[21] * p + M[22] * q + M[23] * r
    h4 = M[24] * u + M[25] * v + M[26] * w + M[27] * p + M[28] * q + M[29] * r
    h5 = M[30] * u + M[31] * v + M[32] * w + M[33] * p + M[34] * q + M[35] * r
    # f = τ - C(ν)ν with C(ν)ν = [ω × h₁, v × h₁ + ω × h₂]
    t0, t1, t2, t3, t4, t5 = tau
    f0 = t0 - (q * h2 - r * h1)
    f1 = t1 - (r * h0 - p * h2)
    f2 = t2 - (p * h1 - q * h0)
    f3 = t3 - (v * h2 - w * h1 + q * h5 - r * h4)
    f4 = t4 - (w * h0 - u * h2 + r * h3 - p * h5)
    f5 = t5 - (u * h1 - v * h0 + p * h4 - q * h3)
    if Dl is not None:
        f0 -= Dl[0] * u + Dl[1] * v + Dl[2] * w + Dl[3] * p + Dl[4] * q + Dl[5] * r
        f1 -= Dl[6] * u + Dl[7] * v + Dl[8] * w + Dl[9] * p + Dl[10] * q + Dl[11] * r
        f2 -= Dl[12] * u + Dl[13] * v + Dl[14] * w + Dl[15] * p + Dl[16] * q + Dl[17] * r
        f3 -= Dl[18] * u + Dl[19] * v + Dl[20] * w + Dl[21] * p + Dl[22] * q + Dl[23] * r
        f4 -= Dl[24] * u + Dl[25] * v + Dl[26] * w + Dl[27] * p + Dl[28] * q + Dl[29] * r
        f5 -= Dl[30] * u + Dl[31] * v + Dl[32] * w + Dl[33] * p + Dl[34] * q + Dl[35] * r
    if dq is not None:
        f0 -= dq[0] * abs(u) * u
        f1 -= dq[1] * abs(v) * v
        f2 -= dq[2] * abs(w) * w
        f3 -= dq[3] * abs(p) * p
        f4 -= dq[4] * abs(q) * q
        f5 -= dq[5] * abs(r) * r
    if W != 0.0 or B != 0.0:
        s = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw)
        kx = s * (qx * qz - qy * qw)
        ky = s * (qy * qz + qx * qw)
        kz = 1.0 - s * (qx * qx + qy * qy)
        net = B - W
        f0 += net * kx
        f1 += net * ky
        f2 += net * kz
        f3 += B * (rb[1] * kz - rb[2] * ky)
        f4 += B * (rb[2] * kx - rb[0] * kz)
        f5 += B * (rb[0] * ky - rb[1] * kx)
        if rg is not None:
            f3 -= W * (rg[1] * kz - rg[2] * ky)
            f4 -= W * (rg[2] * kx - rg[0] * kz)
            f5 -= W * (rg[0] * ky - rg[1] * kx)
    return (Mi[0] * f0 + Mi[1] * f1 + Mi[2] * f2 + Mi[3] * f3 + Mi[4] * f4 + Mi[5] * f5,
            Mi[6] * f0 + Mi[7] * f1 + Mi[8] * f2 + Mi[9] * f3 + Mi[10] * f4 + Mi[11] * f5,
            Mi[12] * f0 + Mi[13] * f1 + Mi[14] * f2 + Mi[15] * f3 + Mi[16] * f4 + Mi[17] * f5,
            Mi[18] * f0 + Mi[19] * f1 + Mi[20] * f2 + Mi[21] * f3 + Mi[22] * f4 + Mi[23] * f5,
            Mi[24] * f0 + Mi[25] * f1 + Mi[26] * f2 + Mi[27] * f3 + Mi[28] * f4 + Mi[29] * f5,
            Mi[30] * f0 + Mi[31] * f1 + Mi[32] * f2 + Mi[33] * f3 + Mi[34] * f4 + Mi[35] * f5)


def _floats(name: str, value, n: int) -> list:
    x = value.tolist() if isinstance(value, np.ndarray) else list(value)
    if len(x) != n:
        raise ValueError(f'{name} must have {n} components, got {len(x)}')
    return x


def accelerations(model: RigidBodyModel, q, nu, tau) -> np.ndarray:
    """
    Body acceleration ``ν̇ = M⁻¹(τ - C_RB(ν)ν - C_A(ν)ν - D(ν)ν - g(q))``.

    ``M⁻¹`` is applied through the solve operator ``L⁻ᵀL⁻¹`` of the Cholesky factor of the
    constant ``M`` (computed once at model construction, never per call).

    Parameters
    ----------
    model : RigidBodyModel
        The rigid body (mass matrix, damping, hydrostatics).
    q : array_like, shape (4,)
        Attitude quaternion ``[x, y, z, w]`` (body → world); normalised internally.
    nu : array_like, shape (6,)
        Body velocity ``[u, v, w, p, q, r]``.
    tau : array_like, shape (6,)
        Resultant external force and moment about the origin, body axes.

    Returns
    -------
    nu_dot : ndarray, shape (6,)

    """
    qq = _floats('q', q, 4)
    if qq[0] ** 2 + qq[1] ** 2 + qq[2] ** 2 + qq[3] ** 2 == 0.0:
        raise ValueError('q must be a non-zero quaternion [x, y, z, w], got all zeros')
    return np.array(_nu_dot(model._fast, *qq, *_floats('nu', nu, 6),
                            _floats('tau', tau, 6)))


def _qexp(tx: float, ty: float, tz: float) -> tuple[float, float, float, float]:
    """
    Return the unit quaternion ``exp(θ/2)`` ``[x, y, z, w]`` of the rotation vector θ (rad).

    ``(sin(|θ|/2) θ/|θ|, cos(|θ|/2))``: unit norm to round-off for every finite θ, the
    identity at θ = 0, and NaN (never an exception) for a non-finite θ.
    """
    a = math.sqrt(tx * tx + ty * ty + tz * tz)
    if a == 0.0:
        return (0.0, 0.0, 0.0, 1.0)
    if not a <= _FLOAT_MAX:                 # inf or NaN: math.sin would raise
        return (math.nan, math.nan, math.nan, math.nan)
    half = 0.5 * a
    s = math.sin(half) / a
    return (s * tx, s * ty, s * tz, math.cos(half))


def _qmul_exp(qx, qy, qz, qw, tx, ty, tz):
    """``q ⊗ exp(θ/2)``, renormalised (NaN, never an exception, if it is not finite)."""
    ex, ey, ez, ew = _qexp(tx, ty, tz)
    x = qw * ex + qx * ew + qy * ez - qz * ey
    y = qw * ey - qx * ez + qy * ew + qz * ex
    z = qw * ez + qx * ey - qy * ex + qz * ew
    w = qw * ew - qx * ex - qy * ey - qz * ez
    n2 = x * x + y * y + z * z + w * w
    inv = 1.0 / math.sqrt(n2) if n2 > 0.0 else math.nan
    return x * inv, y * inv, z * inv, w * inv


_FLOAT_MAX = sys.float_info.max
_NAN13 = (math.nan,) * 13


def _rkmk4(fast, y, t, dt, load=None):
    """
    One RKMK4 step of ``y = [p, q, ν]`` (13 floats), see :func:`rkmk4_step`.

    ``load(q, ν)``, if given, returns a state-dependent wrench (6 floats) added to the held
    ``t`` at every stage, evaluated at that stage's attitude and velocity.
    """
    qx, qy, qz, qw = y[3], y[4], y[5], y[6]
    n2 = qx * qx + qy * qy + qz * qz + qw * qw
    if not 0.0 < n2 <= _FLOAT_MAX:
        return _NAN13                       # zero or non-finite attitude: an invalid state
    inv = 1.0 / math.sqrt(n2)
    q0 = (qx * inv, qy * inv, qz * inv, qw * inv)
    p0, n0 = y[0:3], y[7:13]
    h2 = 0.5 * dt
    h6 = dt / 6.0
    c3 = dt * dt / 8.0
    c5 = dt * dt / 12.0

    if load is None:
        def rates(q, nu):
            return _pos_rate(*q, nu[0], nu[1], nu[2]), _nu_dot(fast, *q, *nu, t)
    else:
        def rates(q, nu):
            ext = load(q, nu)
            tt = [a + b for a, b in zip(t, ext)]
            return _pos_rate(*q, nu[0], nu[1], nu[2]), _nu_dot(fast, *q, *nu, tt)

    # stage 1 at y0
    pd1, nd1 = rates(q0, n0)
    w1 = n0[3:6]
    # stage 2: u2 = ½ k1
    n2s = [a + h2 * b for a, b in zip(n0, nd1)]
    q2 = _qmul_exp(*q0, h2 * w1[0], h2 * w1[1], h2 * w1[2])
    pd2, nd2 = rates(q2, n2s)
    w2 = n2s[3:6]
    # stage 3: u3 = ½ k2 + (1/8) [k1, k2] (right-trivialised: the cross product)
    n3s = [a + h2 * b for a, b in zip(n0, nd2)]
    q3 = _qmul_exp(*q0, h2 * w2[0] + c3 * (w1[1] * w2[2] - w1[2] * w2[1]),
                   h2 * w2[1] + c3 * (w1[2] * w2[0] - w1[0] * w2[2]),
                   h2 * w2[2] + c3 * (w1[0] * w2[1] - w1[1] * w2[0]))
    pd3, nd3 = rates(q3, n3s)
    w3 = n3s[3:6]
    # stage 4: u4 = k3
    n4s = [a + dt * b for a, b in zip(n0, nd3)]
    q4 = _qmul_exp(*q0, dt * w3[0], dt * w3[1], dt * w3[2])
    pd4, nd4 = rates(q4, n4s)
    w4 = n4s[3:6]
    # update: v = (k1 + 2 k2 + 2 k3 + k4)/6 + (1/12) [k1, k4]
    p1 = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in
          zip(p0, pd1, pd2, pd3, pd4)]
    n1 = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in
          zip(n0, nd1, nd2, nd3, nd4)]
    th = [h6 * (b1 + 2.0 * (b2 + b3) + b4) for b1, b2, b3, b4 in zip(w1, w2, w3, w4)]
    q1 = _qmul_exp(*q0, th[0] + c5 * (w1[1] * w4[2] - w1[2] * w4[1]),
                   th[1] + c5 * (w1[2] * w4[0] - w1[0] * w4[2]),
                   th[2] + c5 * (w1[0] * w4[1] - w1[1] * w4[0]))
    return (*p1, *q1, *n1)


def rkmk4_step(model: RigidBodyModel, p, q, nu, tau, dt: float, load=None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""
    Advance ``(p, q, ν)`` by ``dt`` with a 4th-order Lie-group scheme, ``τ`` held.

    Runge–Kutta–Munthe-Kaas of order 4 with two commutators (Munthe-Kaas 1999; Hairer,
    Lubich & Wanner, *Geometric Numerical Integration*, 2nd ed., §IV.8.2) on
    SO(3) × R³ × R⁶. The attitude is never summed: every stage and the update move it by
    an exact exponential, ``q_i = q₀ ⊗ exp(½ u_i)``, with the body rotation vectors

    .. math::

        u_2 = \tfrac{h}{2}\omega_1,\quad
        u_3 = \tfrac{h}{2}\omega_2 + \tfrac{h^2}{8}\,\omega_1\times\omega_2,\quad
        u_4 = h\,\omega_3,\quad
        \Theta = \tfrac{h}{6}(\omega_1 + 2\omega_2 + 2\omega_3 + \omega_4)
                 + \tfrac{h^2}{12}\,\omega_1\times\omega_4,

    (the commutator signs of the right-trivialised ``q̇ = ½ q ⊗ (ω, 0)``), ``q₁ = q₀ ⊗
    exp(½ Θ)``; ``p`` and ``ν`` take the classical RK4 stages and weights. ``q`` is a unit
    quaternion to round-off by construction at any rotation rate (renormalised each step
    against the drift of rounding); there is no rate at which the update fails. A zero or
    non-finite quaternion at the start of the step, or a rate that overflows, gives
    non-finite values, never an exception. Global error is O(dt⁴).

    Parameters
    ----------
    model : RigidBodyModel
        The rigid body (mass matrix, damping, hydrostatics).
    p : array_like, shape (3,)
        Position of the origin in ``world`` (m).
    q : array_like, shape (4,)
        Quaternion ``[x, y, z, w]``, body → world (normalised at the start of the step).
    nu : array_like, shape (6,)
        Body velocity ``[u, v, w, p, q, r]``.
    tau : array_like, shape (6,)
        Body-frame wrench about the origin, held over the step.
    dt : float
        Step (s), > 0.
    load : callable, optional
        ``load(q, ν) -> 6 floats``: a wrench about the origin that depends on the state
        (the hydrodynamic loads), added to ``tau`` at every stage from that stage's unit
        attitude (4 floats) and velocity (6 floats).

    Returns
    -------
    p, q, nu : ndarray, shapes (3,), (4,), (6,)

    """
    if not dt > 0.0 or not math.isfinite(dt):
        raise ValueError(f'dt must be a positive finite time step in s, got {dt!r}')
    y = _floats('p', p, 3) + _floats('q', q, 4) + _floats('nu', nu, 6)
    y = _rkmk4(model._fast, y, _floats('tau', tau, 6), dt, load)
    return np.array(y[0:3]), np.array(y[3:7]), np.array(y[7:13])


def kinetic_energy(model: RigidBodyModel, nu) -> float:
    """``T = ½ νᵀ (M_RB + M_A) ν`` (J): rigid body plus fluid kinetic energy."""
    nu = _vec('nu', nu, 6)
    return 0.5 * float(nu @ model.M @ nu)


def munk_moment(model: RigidBodyModel, nu) -> np.ndarray:
    """
    Moment part of ``-C_A(ν)ν``: ``-(ν₁ × (A₁₁ν₁ + A₁₂ν₂) + ν₂ × (A₂₁ν₁ + A₂₂ν₂))``.

    For pure ``u``, ``w`` on a body with diagonal ``A₁₁`` this is the pitch moment
    ``M = (A₃₃ - A₁₁) u w`` (about +y of FLU). With ``A₃₃ > A₁₁`` (slender body) and
    ``u > 0``, ``w > 0`` it is positive, i.e. nose-down (a positive rotation about +y takes
    +x toward -z), turning the axis away from the velocity: the destabilising Munk moment.
    """
    nu = _vec('nu', nu, 6)
    h = model.added_mass @ nu
    return -(np.cross(nu[:3], h[:3]) + np.cross(nu[3:], h[3:]))

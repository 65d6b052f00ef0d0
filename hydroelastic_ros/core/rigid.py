"""Six-DOF rigid body with added mass inside the mass matrix (Fossen's form).

Equations of motion (DESIGN.md §4; Fossen 2011, *Handbook of Marine Craft Hydrodynamics and
Motion Control*, eqs. 6.43, 6.51):

.. math::

    (M_{RB} + M_A)\\,\\dot\\nu + C_{RB}(\\nu)\\nu + C_A(\\nu)\\nu + D(\\nu)\\nu + g(q) = \\tau,
    \\qquad \\dot p = R(q)\\,\\nu_1, \\qquad \\dot q = \\tfrac12\\, q \\otimes (\\nu_2, 0).

Conventions (dofs.py, DESIGN.md §2): position ``p`` in ``world`` (ENU, z up); unit quaternion
``q = [x, y, z, w]`` (ROS order) rotating ``base_link`` vectors into ``world``; body velocity
``ν = [u, v, w, p, q, r] = [ν₁, ν₂]`` in ``base_link`` (FLU) whose origin is the structural
centre of mass, so ``M_RB = diag(m I₃, I_g)``. ``M_A`` is the 6×6 added mass about that
origin, in the order of ``dofs.RIGID_DOFS``.

For any symmetric 6×6 ``M = [[M₁₁, M₁₂], [M₂₁, M₂₂]]`` the skew-symmetric Coriolis–centripetal
matrix is (formulas.md, "Rigid body with added mass")

.. math::

    C(\\nu) = \\begin{bmatrix} 0 & -S(M_{11}\\nu_1 + M_{12}\\nu_2) \\\\
               -S(M_{11}\\nu_1 + M_{12}\\nu_2) & -S(M_{21}\\nu_1 + M_{22}\\nu_2) \\end{bmatrix},

with ``S(a) b = a × b``; applied to ``ν`` it gives ``C(ν)ν = [ν₂ × h₁, ν₁ × h₁ + ν₂ × h₂]``
where ``h = M ν`` is the generalized momentum. ``C_RB`` is this with ``M_RB`` (Fossen eq. 6.43
with ``r_g = 0``), ``C_A`` with ``M_A`` (eq. 6.51). Because ``νᵀC(ν)ν = 0`` neither does work,
and with ``D = 0``, ``g = 0``, ``τ = 0`` the kinetic energy ``½ νᵀ(M_RB + M_A)ν`` is conserved.

Hot path: :func:`rk4_step` and :func:`accelerations` evaluate the right-hand side in plain
Python floats (no numpy temporaries or scipy calls in the loop) using data cached on the
model at construction, including the Cholesky factor of the constant ``M_RB + M_A`` and the
solve operator built from it once.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import cho_factor, cho_solve

__all__ = ['RigidBodyModel', 'mass_matrix', 'coriolis_rb', 'coriolis_added', 'damping',
           'restoring', 'kinematics', 'accelerations', 'rk4_step', 'kinetic_energy',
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
    """Inertia, damping and hydrostatics of the rigid body, validated at construction.

    Parameters
    ----------
    mass : float
        Structural mass m (kg), > 0.
    inertia : array_like, shape (3, 3)
        Structural inertia tensor ``I_g`` about the origin (= centre of mass), kg m²,
        symmetric positive definite.
    added_mass : array_like, shape (6, 6)
        ``M_A`` about the origin, order ``dofs.RIGID_DOFS`` (kg, kg m, kg m²), symmetric.
    displaced_mass : float
        Mass of the wetted volume ``ρV`` (kg), ≥ 0; buoyancy ``ρV g`` acts at ``r_b``.
    r_b : array_like, shape (3,), optional
        Centre of buoyancy in ``base_link`` (m). Default the origin.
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
    chol : ndarray, shape (6, 6)
        Lower Cholesky factor L of ``M`` (``M = L Lᵀ``), computed once.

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
    linear_damping: np.ndarray = None
    quadratic_damping: np.ndarray = None
    gravity: float = STANDARD_GRAVITY
    M: np.ndarray = field(init=False, repr=False)
    M_rb: np.ndarray = field(init=False, repr=False)
    chol: np.ndarray = field(init=False, repr=False)
    _fast: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        m = _scalar('mass', self.mass, 0.0, strict=True)
        I = _symmetric('inertia', _matrix('inertia', self.inertia, (3, 3)))
        eig = np.linalg.eigvalsh(I)
        if eig.min() <= 0.0:
            raise ValueError(f'inertia must be positive definite, got eigenvalues {eig.tolist()}')
        A = _symmetric('added_mass', _matrix('added_mass', self.added_mass, (6, 6)))
        rho_v = _scalar('displaced_mass', self.displaced_mass, 0.0, strict=False)
        g = _scalar('gravity', self.gravity, 0.0, strict=False)
        rb = np.zeros(3) if self.r_b is None else _matrix('r_b', self.r_b, (3,))
        Dl = (np.zeros((6, 6)) if self.linear_damping is None
              else _matrix('linear_damping', self.linear_damping, (6, 6)))
        dq = (np.zeros(6) if self.quadratic_damping is None
              else _matrix('quadratic_damping', self.quadratic_damping, (6,)))
        if np.any(dq < 0.0):
            raise ValueError(f'quadratic_damping must be >= 0, got {dq.tolist()}')
        Mrb = np.zeros((6, 6))
        Mrb[:3, :3] = m * np.eye(3)
        Mrb[3:, 3:] = I
        M = Mrb + A
        try:
            c, low = cho_factor(M, lower=True)
        except np.linalg.LinAlgError:
            raise ValueError('mass matrix M_RB + M_A must be positive definite, got '
                             f'eigenvalues {np.linalg.eigvalsh(M).tolist()}') from None
        L = np.tril(c)
        Minv = cho_solve((c, low), np.eye(6))
        Minv = 0.5 * (Minv + Minv.T)
        for name, val in (('mass', m), ('inertia', _readonly(I)), ('added_mass', _readonly(A)),
                          ('displaced_mass', rho_v), ('gravity', g), ('r_b', _readonly(rb)),
                          ('linear_damping', _readonly(Dl)),
                          ('quadratic_damping', _readonly(dq)), ('M', _readonly(M)),
                          ('M_rb', _readonly(Mrb)), ('chol', _readonly(L))):
            set_(self, name, val)
        set_(self, '_fast', (
            tuple(M.ravel().tolist()),
            tuple(Minv.ravel().tolist()),
            tuple(Dl.ravel().tolist()) if np.any(Dl) else None,
            tuple(dq.tolist()) if np.any(dq) else None,
            m * g,                 # weight W
            rho_v * g,             # buoyancy B
            tuple(rb.tolist()),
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
    """Rigid-body Coriolis–centripetal matrix, Fossen (2011) eq. 6.43 with ``r_g = 0``.

    .. math:: C_{RB}(\\nu) = \\begin{bmatrix} 0 & -m S(\\nu_1) \\\\ -m S(\\nu_1) &
              -S(I_g \\nu_2) \\end{bmatrix}

    Skew-symmetric for every ``ν`` (shape (6,)).
    """
    return _m2c(model.M_rb, _vec('nu', nu, 6))


def coriolis_added(model: RigidBodyModel, nu) -> np.ndarray:
    """Added-mass Coriolis–centripetal matrix, Fossen (2011) eq. 6.51.

    .. math:: C_A(\\nu) = \\begin{bmatrix} 0 & -S(A_{11}\\nu_1 + A_{12}\\nu_2) \\\\
              -S(A_{11}\\nu_1 + A_{12}\\nu_2) & -S(A_{21}\\nu_1 + A_{22}\\nu_2) \\end{bmatrix}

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
    """Generalized restoring force ``g(q)`` (left-hand side, about the origin).

    With ``k = Rᵀ e_z`` the world vertical in body axes, weight ``W = m g`` at the origin
    (the centre of mass) and buoyancy ``B = ρV g`` at ``r_b``:

    .. math:: g(q) = -\\begin{bmatrix} (B - W)\\,k \\\\ B\\, r_b \\times k \\end{bmatrix}.

    For a pure pitch θ and ``r_b = (0, 0, z_b)`` the moment part is ``+B z_b sin θ``, i.e. a
    restoring moment ``-B z_b sin θ`` on the right-hand side.
    """
    qx, qy, qz, qw = _vec('q', q, 4).tolist()
    if qx * qx + qy * qy + qz * qz + qw * qw == 0.0:
        raise ValueError('q must be a non-zero quaternion [x, y, z, w], got all zeros')
    k = np.array(_body_up(qx, qy, qz, qw))
    _, _, _, _, W, B, rb = model._fast
    return -np.concatenate([(B - W) * k, B * np.cross(rb, k)])


def kinematics(q, nu) -> tuple[np.ndarray, np.ndarray]:
    """``ṗ = R(q) ν₁`` (world) and ``q̇ = ½ q ⊗ (ν₂, 0)`` in ``[x, y, z, w]`` order.

    ``R(q)`` is evaluated as ``R(q/|q|)`` so the position rate is a true rotation of ``ν₁``.
    """
    qx, qy, qz, qw = _vec('q', q, 4).tolist()
    pd, qd = _kin(qx, qy, qz, qw, *_vec('nu', nu, 6).tolist())
    return np.array(pd), np.array(qd)


def _kin(qx, qy, qz, qw, u, v, w, p, q, r):
    s = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw)
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    xw, yw, zw = qx * qw, qy * qw, qz * qw
    pd = ((1.0 - s * (yy + zz)) * u + s * (xy - zw) * v + s * (xz + yw) * w,
          s * (xy + zw) * u + (1.0 - s * (xx + zz)) * v + s * (yz - xw) * w,
          s * (xz - yw) * u + s * (yz + xw) * v + (1.0 - s * (xx + yy)) * w)
    qd = (0.5 * (qw * p + qy * r - qz * q),
          0.5 * (qw * q + qz * p - qx * r),
          0.5 * (qw * r + qx * q - qy * p),
          -0.5 * (qx * p + qy * q + qz * r))
    return pd, qd


def _nu_dot(fast, qx, qy, qz, qw, u, v, w, p, q, r, tau):
    """ν̇ = M⁻¹ (τ - C(ν)ν - D(ν)ν - g(q)) in floats; C for M = M_RB + M_A (C linear in M)."""
    M, Mi, Dl, dq, W, B, rb = fast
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
    """Body acceleration ``ν̇ = M⁻¹(τ - C_RB(ν)ν - C_A(ν)ν - D(ν)ν - g(q))``.

    ``M⁻¹`` is applied through the solve operator ``L⁻ᵀL⁻¹`` of the Cholesky factor of the
    constant ``M`` (computed once at model construction, never per call).

    Parameters
    ----------
    model : RigidBodyModel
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


def rk4_step(model: RigidBodyModel, p, q, nu, tau, dt: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance ``(p, q, ν)`` by ``dt`` with classical RK4, ``τ`` held over the step.

    The 13-component state ``[p, q, ν]`` is integrated as one ODE, ``q`` is renormalised at
    the end of the step (``R`` is evaluated from ``q/|q|`` at every stage). Global error is
    O(dt⁴).

    Parameters
    ----------
    model : RigidBodyModel
    p : array_like, shape (3,)
        Position of the origin in ``world`` (m).
    q : array_like, shape (4,)
        Quaternion ``[x, y, z, w]``, body → world.
    nu : array_like, shape (6,)
        Body velocity ``[u, v, w, p, q, r]``.
    tau : array_like, shape (6,)
        Body-frame wrench about the origin, held over the step.
    dt : float
        Step (s), > 0.

    Returns
    -------
    p, q, nu : ndarray, shapes (3,), (4,), (6,)
    """
    if not dt > 0.0 or not math.isfinite(dt):
        raise ValueError(f'dt must be a positive finite time step in s, got {dt!r}')
    fast = model._fast
    y = _floats('p', p, 3) + _floats('q', q, 4) + _floats('nu', nu, 6)
    t = _floats('tau', tau, 6)
    n2 = y[3] * y[3] + y[4] * y[4] + y[5] * y[5] + y[6] * y[6]
    if not n2 > 0.0:
        raise ValueError(f'q must be a non-zero finite quaternion [x, y, z, w], got {y[3:7]}')
    h2 = 0.5 * dt

    def rates(s):
        pd, qd = _kin(*s[3:13])
        return (*pd, *qd, *_nu_dot(fast, *s[3:13], t))

    k1 = rates(y)
    k2 = rates([a + h2 * b for a, b in zip(y, k1)])
    k3 = rates([a + h2 * b for a, b in zip(y, k2)])
    k4 = rates([a + dt * b for a, b in zip(y, k3)])
    h6 = dt / 6.0
    y = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)]
    inv = 1.0 / math.sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5] + y[6] * y[6])
    return (np.array(y[0:3]), np.array([y[3] * inv, y[4] * inv, y[5] * inv, y[6] * inv]),
            np.array(y[7:13]))


def kinetic_energy(model: RigidBodyModel, nu) -> float:
    """``T = ½ νᵀ (M_RB + M_A) ν`` (J): rigid body plus fluid kinetic energy."""
    nu = _vec('nu', nu, 6)
    return 0.5 * float(nu @ model.M @ nu)


def munk_moment(model: RigidBodyModel, nu) -> np.ndarray:
    """Moment part of ``-C_A(ν)ν``: ``-(ν₁ × (A₁₁ν₁ + A₁₂ν₂) + ν₂ × (A₂₁ν₁ + A₂₂ν₂))``.

    For pure ``u``, ``w`` on a body with diagonal ``A₁₁`` this is the pitch moment
    ``M = (A₃₃ - A₁₁) u w`` (about +y of FLU). With ``A₃₃ > A₁₁`` (slender body) and
    ``u > 0``, ``w > 0`` it is positive, i.e. nose-down (a positive rotation about +y takes
    +x toward -z), turning the axis away from the velocity: the destabilising Munk moment.
    """
    nu = _vec('nu', nu, 6)
    h = model.added_mass @ nu
    return -(np.cross(nu[:3], h[:3]) + np.cross(nu[3:], h[3:]))

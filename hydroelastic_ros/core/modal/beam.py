r"""
Straight 3-D beam finite elements on the body x axis.

Two-node elements with the six DOFs per node of :mod:`hydroelastic_ros.core.modal.dofs`
``(u, v, w, rx, ry, rz)``: axial (u), torsion (rx), bending in the x–y plane (v, rz) and
bending in the x–z plane (w, ry). The four actions are uncoupled for a straight beam whose
shear centre and centroid lie on the x axis.

Bending, one plane at a time
----------------------------
Each plane is written once, in a *positive* convention with deflection :math:`d` and section
rotation :math:`\theta` such that :math:`\theta = d'` for Euler–Bernoulli. The x–y plane is
already positive (:math:`d = v`, :math:`\theta = r_z`, ``rz = +dv/dx``). The x–z plane has
``ry = -dw/dx``, so :math:`d = w`, :math:`\theta = -r_y`: its element matrices are the positive
ones congruence-transformed by :math:`S = \mathrm{diag}(1, -1, 1, -1)`, which flips the sign of
every deflection–rotation coupling term.

Timoshenko (shear deformation, rotary inertia): the two-node *interdependent interpolation
element* (IIE) of Reddy (1997) and Friedman & Kosmatka (1993). With :math:`\xi = s/L`,
:math:`\Phi = 12 EI / (\kappa G A\, L^2)` and :math:`\mu = 1/(1 + \Phi)`, for nodal values
:math:`(d_a, \theta_a, d_b, \theta_b)`

.. math::

    N_1 &= \mu\,[1 - 3\xi^2 + 2\xi^3 + \Phi(1 - \xi)], &
    N_2 &= \mu L\,[\xi - 2\xi^2 + \xi^3 + \tfrac{\Phi}{2}(\xi - \xi^2)], \\
    N_3 &= \mu\,[3\xi^2 - 2\xi^3 + \Phi\xi], &
    N_4 &= \mu L\,[-\xi^2 + \xi^3 - \tfrac{\Phi}{2}(\xi - \xi^2)], \\
    M_1 &= -M_3 = \mu\,\tfrac{6}{L}(\xi^2 - \xi), &
    M_2 &= \mu\,[1 - 4\xi + 3\xi^2 + \Phi(1 - \xi)], \quad
    M_4 = \mu\,[-2\xi + 3\xi^2 + \Phi\xi],

:math:`d = N q`, :math:`\theta = M q`. These solve the homogeneous static Timoshenko equations
:math:`EI\theta'' + \kappa GA (d' - \theta) = 0`, :math:`(\kappa GA (d' - \theta))' = 0`, so the
stiffness is the exact one (nodal values exact for any static load with consistent nodal loads),
and there is no shear locking: the shear strain
:math:`\gamma = d' - \theta = (\mu\Phi/L)\,[d_b - d_a - L(\theta_a + \theta_b)/2]` is constant
per element and vanishes for rigid motions and as Φ → 0. Element matrices

.. math::

    K_e = \int_0^L EI\, M'^T M' + \kappa G A\, \gamma^T \gamma \; ds, \qquad
    M_e = \int_0^L \rho A\, N^T N + \rho I\, M^T M \; ds

(here M is the row of rotation shape functions M_1..M_4),

evaluated by 4-point Gauss–Legendre quadrature, which is exact for these polynomials
(degree ≤ 6); K equals the closed form
:math:`\frac{EI}{(1+\Phi)L^3}[12, 6L, -12, 6L;\ 6L, (4+\Phi)L^2, -6L, (2-\Phi)L^2; \ldots]`
and M the consistent mass of Friedman & Kosmatka (1993), eq. (14).

Convergence: the IIE frequencies converge as h⁴ while the element is long compared with the
shear length √(EI/κGA) (about the radius of gyration), and as h² once it is shorter (two nodal
DOFs for two fields); a thick body needs a finer mesh than its Euler model for the same
accuracy (see the tests for measured rates).

Euler–Bernoulli is the same element with :math:`\Phi = 0`: Hermite cubics, :math:`\theta = d'`,
the classical consistent mass :math:`\rho A L/420\,[156, 22L, 54, -13L; \ldots]`. Rotary inertia
(Rayleigh beam) is off by default for Euler, as in the seed paper, and on for Timoshenko.

Axial and torsion: linear two-node elements with consistent mass,
:math:`K = (EA/L)[1, -1; -1, 1]`, :math:`M = (mL/6)[2, 1; 1, 2]` (and GJ, polar for torsion).

References
----------
J. N. Reddy (1997), On locking-free shear deformable beam finite elements, Comput. Methods Appl.
Mech. Engrg. 149:113–132.
Z. Friedman and J. B. Kosmatka (1993), An improved two-node Timoshenko beam finite element,
Computers & Structures 47(3):473–481.
S. M. Han, H. Benaroya and T. Wei (1999), Dynamics of transversely vibrating beams using four
engineering theories, J. Sound Vib. 225(5):935–988 (closed forms used by the tests).

"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from .dofs import NDOF_NODE, rigid_shapes, RX, RY, RZ, U, V, W

__all__ = [
    'MODELS',
    'BeamProperties',
    'LumpedMass',
    'element_matrices',
    'assemble',
    'interpolate',
    'point_load_matrix',
    'distributed_mass_matrix',
    'total_mass',
    'rigid_mass_properties',
    'mass_properties',
]

MODELS = ('euler', 'timoshenko')
FIELDS = ('u', 'v', 'w', 'rx', 'ry', 'rz', 'dv', 'dw')

# local 12-DOF indices of each action, [node a, node b]
_AXIAL = np.array([U, NDOF_NODE + U])
_TORSION = np.array([RX, NDOF_NODE + RX])
_XY = np.array([V, RZ, NDOF_NODE + V, NDOF_NODE + RZ])      # (v, rz): positive plane
_XZ = np.array([W, RY, NDOF_NODE + W, NDOF_NODE + RY])      # (w, ry): theta = -ry
_S_XY = np.array([1.0, 1.0, 1.0, 1.0])
_S_XZ = np.array([1.0, -1.0, 1.0, -1.0])

_GAUSS_XI, _GAUSS_W = np.polynomial.legendre.leggauss(4)
_GAUSS_XI = 0.5 * (_GAUSS_XI + 1.0)       # on [0, 1]
_GAUSS_W = 0.5 * _GAUSS_W


# --------------------------------------------------------------------------------------------
# properties
# --------------------------------------------------------------------------------------------

def _as_property(name: str, value, n_elem: int | None, *, allow_zero: bool,
                 allow_none: bool = False) -> np.ndarray | None:
    if value is None:
        if allow_none:
            return None
        raise ValueError(f'BeamProperties.{name} is None; expected an array of length n_elem')
    a = np.array(value, dtype=float, copy=True)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f'BeamProperties.{name} has shape {a.shape}; expected a non-empty 1-D '
                         f'array with one value per element')
    if n_elem is not None and a.size != n_elem:
        raise ValueError(f'BeamProperties.{name} has length {a.size}; expected n_elem = {n_elem} '
                         f'(the length of EA)')
    if not np.all(np.isfinite(a)):
        raise ValueError(f'BeamProperties.{name} = {a} has non-finite entries; expected finite')
    bad = (a < 0.0) if allow_zero else (a <= 0.0)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        rng = '>= 0' if allow_zero else '> 0'
        raise ValueError(f'BeamProperties.{name}[{i}] = {a[i]!r}; expected {rng}')
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class BeamProperties:
    r"""
    Section properties, constant over each element (arrays of length ``n_elem``).

    Parameters
    ----------
    EA : array_like
        Axial stiffness E·A [N].
    EIy : array_like
        Bending stiffness E·I_y [N·m²] of the x–z plane (w, ry), :math:`I_y = \int z^2 dA`.
    EIz : array_like
        Bending stiffness E·I_z [N·m²] of the x–y plane (v, rz), :math:`I_z = \int y^2 dA`.
    GAy : array_like or None
        Effective shear stiffness κ·G·A [N] of the **x–z plane** (w, ry): it pairs with ``EIy``
        (transverse shear force along z). Only needed for ``model='timoshenko'``.
    GAz : array_like or None
        Effective shear stiffness κ·G·A [N] of the **x–y plane** (v, rz), paired with ``EIz``.
    GJ : array_like
        Torsional stiffness [N·m²].
    mass : array_like
        Mass per unit length ρA [kg/m].
    rot_y : array_like
        Rotary inertia per unit length ρI_y [kg·m] of the x–z plane (section rotation ry).
        Used by Timoshenko, and by Euler only when rotary inertia is asked for. May be 0.
    rot_z : array_like
        Rotary inertia per unit length ρI_z [kg·m] of the x–y plane (rz). May be 0.
    polar : array_like
        Mass polar moment per unit length ρJ_p [kg·m] (torsion, rx).

    Raises
    ------
    ValueError
        If a property is not a finite 1-D array of the common length, if EA, EI, GA, GJ,
        mass or polar are not > 0, or if rot_y, rot_z are < 0.

    """

    EA: np.ndarray
    EIy: np.ndarray
    EIz: np.ndarray
    GAy: np.ndarray | None
    GAz: np.ndarray | None
    GJ: np.ndarray
    mass: np.ndarray
    rot_y: np.ndarray
    rot_z: np.ndarray
    polar: np.ndarray

    def __post_init__(self) -> None:
        ea = _as_property('EA', self.EA, None, allow_zero=False)
        n = ea.size
        object.__setattr__(self, 'EA', ea)
        for name in ('EIy', 'EIz', 'GJ', 'mass', 'polar'):
            object.__setattr__(self, name, _as_property(name, getattr(self, name), n,
                                                        allow_zero=False))
        for name in ('GAy', 'GAz'):
            object.__setattr__(self, name, _as_property(name, getattr(self, name), n,
                                                        allow_zero=False, allow_none=True))
        for name in ('rot_y', 'rot_z'):
            object.__setattr__(self, name, _as_property(name, getattr(self, name), n,
                                                        allow_zero=True))

    @property
    def n_elem(self) -> int:
        """Return the number of elements the properties describe."""
        return int(self.EA.size)

    @classmethod
    def uniform(cls, n_elem: int, *, EA: float, EIy: float, EIz: float, GJ: float, mass: float,
                polar: float, GAy: float | None = None, GAz: float | None = None,
                rot_y: float = 0.0, rot_z: float = 0.0) -> 'BeamProperties':
        """Give the same scalar properties to each of ``n_elem`` elements (see the class)."""
        if int(n_elem) != n_elem or n_elem < 1:
            raise ValueError(f'n_elem = {n_elem!r}; expected an integer >= 1')
        n = int(n_elem)

        def full(v):
            return None if v is None else np.full(n, float(v))

        return cls(EA=full(EA), EIy=full(EIy), EIz=full(EIz), GAy=full(GAy), GAz=full(GAz),
                   GJ=full(GJ), mass=full(mass), rot_y=full(rot_y), rot_z=full(rot_z),
                   polar=full(polar))

    def element(self, e: int) -> 'BeamProperties':
        """Properties of element ``e`` alone (arrays of length 1)."""
        if not 0 <= e < self.n_elem:
            raise ValueError(f'element index e = {e}; expected 0 <= e < {self.n_elem}')

        def pick(a):
            return None if a is None else a[e:e + 1]

        return BeamProperties(EA=pick(self.EA), EIy=pick(self.EIy), EIz=pick(self.EIz),
                              GAy=pick(self.GAy), GAz=pick(self.GAz), GJ=pick(self.GJ),
                              mass=pick(self.mass), rot_y=pick(self.rot_y),
                              rot_z=pick(self.rot_z), polar=pick(self.polar))


@dataclass(frozen=True)
class LumpedMass:
    """
    Rigid point mass at a node, with its own rotary inertia about the node [kg, kg·m²].

    ``mass`` adds to u, v, w; ``Ixx``, ``Iyy``, ``Izz`` to rx, ry, rz of ``node``.

    ``z`` [m] puts the mass off the axis, at (0, 0, z) on the node's section (body z up; a
    ballast below the axis has z < 0). The section is rigid, so the point moves by
    G q = (u + ry·z, v − rx·z, w) (:mod:`.dofs`) and its mass enters as m GᵀG: the
    couplings m z of u–ry and −m z of v–rx, and m z² on rx and ry. The rigid shapes then see
    the first moment m z (surge–pitch and sway–roll coupling, Fossen's −m S(r_g)) and the
    parallel-axis inertia. With z = 0 nothing but the diagonal is touched.
    """

    node: int
    mass: float
    Ixx: float = 0.0
    Iyy: float = 0.0
    Izz: float = 0.0
    z: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.node, bool) or int(self.node) != self.node:
            raise ValueError(f'LumpedMass.node = {self.node!r}; expected an integer node index')
        object.__setattr__(self, 'node', int(self.node))
        for name in ('mass', 'Ixx', 'Iyy', 'Izz'):
            val = float(getattr(self, name))
            if not np.isfinite(val) or val < 0.0:
                raise ValueError(f'LumpedMass.{name} = {val!r}; expected finite and >= 0')
            object.__setattr__(self, name, val)
        z = float(self.z)
        if not np.isfinite(z):
            raise ValueError(f'LumpedMass.z = {self.z!r}; expected finite')
        object.__setattr__(self, 'z', z)


# --------------------------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------------------------

def _check_model(model: str) -> str:
    if model not in MODELS:
        raise ValueError(f'model = {model!r}; expected one of {MODELS}')
    return model


def _check_nodes(nodes_x) -> np.ndarray:
    x = np.asarray(nodes_x, dtype=float)
    if x.ndim != 1 or x.size < 2:
        raise ValueError(f'nodes_x has shape {x.shape}; expected a 1-D array of >= 2 stations')
    if not np.all(np.isfinite(x)):
        raise ValueError('nodes_x has non-finite entries; expected finite stations [m]')
    h = np.diff(x)
    if np.any(h <= 0.0):
        i = int(np.flatnonzero(h <= 0.0)[0])
        raise ValueError(f'nodes_x is not strictly increasing: element {i} has length {h[i]!r};'
                         f' expected > 0')
    return x


def _check_props(props: BeamProperties | None, n_elem: int, model: str,
                 needed: bool) -> BeamProperties | None:
    if props is None:
        if needed:
            raise ValueError(f'props is None; model = {model!r} needs BeamProperties '
                             f'(with GAy, GAz) for the shear parameter')
        return None
    if not isinstance(props, BeamProperties):
        raise ValueError(f'props is {type(props).__name__}; expected BeamProperties')
    if props.n_elem != n_elem:
        raise ValueError(f'props has n_elem = {props.n_elem}; expected len(nodes_x) - 1 = '
                         f'{n_elem}')
    if model == 'timoshenko' and (props.GAy is None or props.GAz is None):
        raise ValueError("BeamProperties.GAy/GAz is None; model = 'timoshenko' needs the shear "
                         'stiffness κGA > 0 of both planes')
    return props


# --------------------------------------------------------------------------------------------
# shape functions
# --------------------------------------------------------------------------------------------

def _bending_shapes(xi: np.ndarray, length: float, phi: float):
    r"""
    IIE shape functions of one positive bending plane at ``xi`` in [0, 1].

    ``length`` and ``phi`` may be scalars or arrays broadcasting with ``xi`` (one value per
    station). Returns ``N, dN, Mr, dMr`` each of shape ``(len(xi), 4)`` for the nodal vector
    :math:`(d_a, \theta_a, d_b, \theta_b)`: deflection d = N q, slope d' = dN q,
    section rotation θ = Mr q and its derivative θ' = dMr q. ``phi = 0`` gives Hermite cubics.
    """
    s = np.asarray(xi, dtype=float)
    L = np.asarray(length, dtype=float)
    phi = np.asarray(phi, dtype=float)
    mu = (1.0 / (1.0 + phi))[..., None]     # broadcasts over the 4 shape functions
    s2, s3 = s * s, s * s * s
    N = mu * np.stack([
        1.0 - 3.0 * s2 + 2.0 * s3 + phi * (1.0 - s),
        L * (s - 2.0 * s2 + s3 + 0.5 * phi * (s - s2)),
        3.0 * s2 - 2.0 * s3 + phi * s,
        L * (-s2 + s3 - 0.5 * phi * (s - s2)),
    ], axis=-1)
    dN = mu * np.stack([
        (-6.0 * s + 6.0 * s2 - phi) / L,
        1.0 - 4.0 * s + 3.0 * s2 + 0.5 * phi * (1.0 - 2.0 * s),
        (6.0 * s - 6.0 * s2 + phi) / L,
        -2.0 * s + 3.0 * s2 - 0.5 * phi * (1.0 - 2.0 * s),
    ], axis=-1)
    m1 = 6.0 * (s2 - s) / L
    Mr = mu * np.stack([
        m1,
        1.0 - 4.0 * s + 3.0 * s2 + phi * (1.0 - s),
        -m1,
        -2.0 * s + 3.0 * s2 + phi * s,
    ], axis=-1)
    dm1 = 6.0 * (2.0 * s - 1.0) / L ** 2
    dMr = mu * np.stack([
        dm1,
        (-4.0 + 6.0 * s - phi) / L,
        -dm1,
        (-2.0 + 6.0 * s + phi) / L,
    ], axis=-1)
    return N, dN, Mr, dMr


def _phi(EI: float, GA: float | None, length: float, model: str) -> float:
    """Shear parameter Φ = 12 EI / (κGA L²); 0 for Euler–Bernoulli."""
    if model == 'euler':
        return 0.0
    return 12.0 * EI / (GA * length ** 2)


def _plane_matrices(length: float, EI: float, GA: float | None, rho_a: float, rho_i: float,
                    model: str) -> tuple[np.ndarray, np.ndarray]:
    """4×4 stiffness and consistent mass of one positive bending plane."""
    phi = _phi(EI, GA, length, model)
    N, dN, Mr, dMr = _bending_shapes(_GAUSS_XI, length, phi)
    w = _GAUSS_W * length
    k = EI * np.einsum('q,qi,qj->ij', w, dMr, dMr)
    if model == 'timoshenko':
        # shear strain d' - theta = dN - Mr, constant along the element; the closed form
        # avoids the cancellation of dN - Mr when phi is small
        g = phi / ((1.0 + phi) * length) * np.array([-1.0, -0.5 * length, 1.0, -0.5 * length])
        k = k + GA * length * np.outer(g, g)
    m = rho_a * np.einsum('q,qi,qj->ij', w, N, N)
    if rho_i > 0.0:
        m = m + rho_i * np.einsum('q,qi,qj->ij', w, Mr, Mr)
    return 0.5 * (k + k.T), 0.5 * (m + m.T)


def _scalar_props(props_e: BeamProperties, model: str) -> dict:
    if not isinstance(props_e, BeamProperties):
        raise ValueError(f'props_e is {type(props_e).__name__}; expected BeamProperties')
    if props_e.n_elem != 1:
        raise ValueError(f'props_e has n_elem = {props_e.n_elem}; expected 1 (use '
                         f'props.element(e))')
    if model == 'timoshenko' and (props_e.GAy is None or props_e.GAz is None):
        raise ValueError("BeamProperties.GAy/GAz is None; model = 'timoshenko' needs the shear "
                         'stiffness κGA > 0 of both planes')
    out = {}
    for name in ('EA', 'EIy', 'EIz', 'GAy', 'GAz', 'GJ', 'mass', 'rot_y', 'rot_z', 'polar'):
        a = getattr(props_e, name)
        out[name] = None if a is None else float(a[0])
    return out


# --------------------------------------------------------------------------------------------
# element and assembly
# --------------------------------------------------------------------------------------------

def element_matrices(length: float, props_e: BeamProperties, model: str = 'euler', *,
                     rotary_inertia: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    r"""
    Local 12×12 stiffness and consistent mass of one element.

    DOF order ``[u, v, w, rx, ry, rz]`` of node a, then of node b (see module docstring for
    the formulations).

    Parameters
    ----------
    length : float
        Element length L > 0 [m].
    props_e : BeamProperties
        Properties of this element (``n_elem == 1``, e.g. ``props.element(e)``).
    model : {'euler', 'timoshenko'}
        Euler–Bernoulli (Hermite cubics) or Timoshenko (interdependent interpolation).
    rotary_inertia : bool or None
        Include the ρI θ̇² kinetic energy of the section rotation. ``None``: False for Euler
        (as in the seed paper), True for Timoshenko.

    Returns
    -------
    Ke, Me : ndarray, shape (12, 12)
        Symmetric; Ke is positive semidefinite with the six rigid motions in its null space,
        Me positive definite.

    """
    model = _check_model(model)
    L = float(length)
    if not np.isfinite(L) or L <= 0.0:
        raise ValueError(f'element length = {length!r}; expected finite and > 0 [m]')
    p = _scalar_props(props_e, model)
    rot = (model == 'timoshenko') if rotary_inertia is None else bool(rotary_inertia)
    Ke = np.zeros((12, 12))
    Me = np.zeros((12, 12))
    bar_k = np.array([[1.0, -1.0], [-1.0, 1.0]]) / L
    bar_m = np.array([[2.0, 1.0], [1.0, 2.0]]) * L / 6.0
    Ke[np.ix_(_AXIAL, _AXIAL)] = p['EA'] * bar_k
    Me[np.ix_(_AXIAL, _AXIAL)] = p['mass'] * bar_m
    Ke[np.ix_(_TORSION, _TORSION)] = p['GJ'] * bar_k
    Me[np.ix_(_TORSION, _TORSION)] = p['polar'] * bar_m
    for idx, sgn, EI, GA, rho_i in (
            (_XY, _S_XY, p['EIz'], p['GAz'], p['rot_z']),
            (_XZ, _S_XZ, p['EIy'], p['GAy'], p['rot_y'])):
        k, m = _plane_matrices(L, EI, GA, p['mass'], rho_i if rot else 0.0, model)
        ss = np.outer(sgn, sgn)
        Ke[np.ix_(idx, idx)] = ss * k
        Me[np.ix_(idx, idx)] = ss * m
    return Ke, Me


def _element_dofs(e: int) -> np.ndarray:
    return np.arange(NDOF_NODE * e, NDOF_NODE * (e + 2))


def assemble(nodes_x, props: BeamProperties, model: str = 'euler',
             lumped: Iterable[LumpedMass] = (), *,
             rotary_inertia: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """
    Global stiffness and mass of the free–free beam.

    Parameters
    ----------
    nodes_x : array_like, shape (n,)
        Strictly increasing node stations on the body x axis [m].
    props : BeamProperties
        Element properties, ``n_elem == n - 1``.
    model : {'euler', 'timoshenko'}
        Beam theory (see :func:`element_matrices`).
    lumped : iterable of LumpedMass
        Point masses added to M at their nodes (off the axis through their ``z``).
    rotary_inertia : bool or None
        See :func:`element_matrices`.

    Returns
    -------
    K, M : ndarray, shape (6n, 6n)
        Dense, symmetric. Global index of (node i, component c) is ``6*i + c``.

    """
    model = _check_model(model)
    x = _check_nodes(nodes_x)
    n = x.size
    props = _check_props(props, n - 1, model, needed=True)
    ndof = NDOF_NODE * n
    K = np.zeros((ndof, ndof))
    M = np.zeros((ndof, ndof))
    h = np.diff(x)
    for e in range(n - 1):
        ke, me = element_matrices(h[e], props.element(e), model, rotary_inertia=rotary_inertia)
        d = _element_dofs(e)
        K[np.ix_(d, d)] += ke
        M[np.ix_(d, d)] += me
    for lm in lumped:
        if not isinstance(lm, LumpedMass):
            raise ValueError(f'lumped entry is {type(lm).__name__}; expected LumpedMass')
        if not 0 <= lm.node < n:
            raise ValueError(f'LumpedMass.node = {lm.node}; expected 0 <= node < {n}')
        b = NDOF_NODE * lm.node
        M[b + U, b + U] += lm.mass
        M[b + V, b + V] += lm.mass
        M[b + W, b + W] += lm.mass
        M[b + RX, b + RX] += lm.Ixx
        M[b + RY, b + RY] += lm.Iyy
        M[b + RZ, b + RZ] += lm.Izz
        if lm.z != 0.0:
            mz, mzz = lm.mass * lm.z, lm.mass * lm.z * lm.z
            M[b + U, b + RY] += mz
            M[b + RY, b + U] += mz
            M[b + V, b + RX] -= mz
            M[b + RX, b + V] -= mz
            M[b + RX, b + RX] += mzz
            M[b + RY, b + RY] += mzz
    return 0.5 * (K + K.T), 0.5 * (M + M.T)


# --------------------------------------------------------------------------------------------
# fields at stations
# --------------------------------------------------------------------------------------------

def _locate(x: np.ndarray, x_query) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Element index, local coordinate ξ in [0, 1] and query array of each station."""
    xq = np.atleast_1d(np.asarray(x_query, dtype=float))
    if xq.ndim != 1:
        raise ValueError(f'x_query has shape {np.shape(x_query)}; expected a scalar or 1-D array')
    if not np.all(np.isfinite(xq)):
        raise ValueError('x_query has non-finite entries; expected finite stations [m]')
    tol = 1e-9 * (x[-1] - x[0])
    out = (xq < x[0] - tol) | (xq > x[-1] + tol)
    if np.any(out):
        bad = xq[out][0]
        raise ValueError(f'station x = {bad!r} lies outside the beam; expected '
                         f'{x[0]!r} <= x <= {x[-1]!r}')
    xq = np.clip(xq, x[0], x[-1])
    e = np.clip(np.searchsorted(x, xq, side='right') - 1, 0, x.size - 2)
    xi = np.clip((xq - x[e]) / (x[e + 1] - x[e]), 0.0, 1.0)
    return e, xi, xq


def interpolate(nodes_x, x_query, model: str = 'euler',
                props: BeamProperties | None = None) -> dict[str, np.ndarray]:
    r"""
    Matrices mapping the global DOF vector to the fields at stations ``x_query``.

    For a DOF vector q of length 6n, ``out['w'] @ q`` is the deflection w at each station.
    Fields are interpolated with the element's own shape functions: linear for u and rx;
    for bending, Hermite cubics (Euler, so ``ry = -dw``, ``rz = dv`` exactly) or the
    Timoshenko IIE functions (section rotation and slope differ by the shear strain).
    At a node shared by two elements the values are continuous; a slope ``dv``/``dw`` of
    Timoshenko is taken from the element on the right (the last element at the tail end).

    Parameters
    ----------
    nodes_x : array_like, shape (n,)
        Node stations [m].
    x_query : float or array_like, shape (nq,)
        Stations with ``nodes_x[0] <= x <= nodes_x[-1]`` (a relative tolerance of 1e-9 of
        the beam length is allowed and clipped).
    model : {'euler', 'timoshenko'}
        Beam theory.
    props : BeamProperties, optional
        Needed for Timoshenko (shear parameter Φ of each element); ignored for Euler.

    Returns
    -------
    dict of ndarray, shape (nq, 6n)
        Keys ``'u', 'v', 'w', 'rx', 'ry', 'rz'`` (displacements and section rotations) and
        ``'dv', 'dw'`` (slopes dv/dx, dw/dx).

    """
    model = _check_model(model)
    x = _check_nodes(nodes_x)
    props = _check_props(props, x.size - 1, model, needed=(model == 'timoshenko'))
    e, xi, _ = _locate(x, x_query)
    nq, ndof = e.size, NDOF_NODE * x.size
    out = {k: np.zeros((nq, ndof)) for k in FIELDS}
    L = np.diff(x)[e]
    rows = np.arange(nq)
    b = NDOF_NODE * e
    for key, comp in (('u', U), ('rx', RX)):
        out[key][rows, b + comp] = 1.0 - xi
        out[key][rows, b + NDOF_NODE + comp] = xi
    for idx, sgn, EI, GA, keys, rsign in (
            (_XY, _S_XY, None if props is None else props.EIz,
             None if props is None else props.GAz, ('v', 'dv', 'rz'), 1.0),
            (_XZ, _S_XZ, None if props is None else props.EIy,
             None if props is None else props.GAy, ('w', 'dw', 'ry'), -1.0)):
        phi = np.zeros(nq) if model == 'euler' else 12.0 * EI[e] / (GA[e] * L ** 2)
        N, dN, Mr, _ = _bending_shapes(xi, L, phi)
        cols = b[:, None] + idx[None, :]
        out[keys[0]][rows[:, None], cols] = N * sgn
        out[keys[1]][rows[:, None], cols] = dN * sgn
        out[keys[2]][rows[:, None], cols] = rsign * Mr * sgn       # ry = -theta, rz = +theta
    return out


def point_load_matrix(nodes_x, x: float, model: str = 'euler',
                      props: BeamProperties | None = None) -> np.ndarray:
    r"""
    Consistent nodal loads of a wrench applied at station ``x``.

    The wrench :math:`F = [F_x, F_y, F_z, M_x, M_y, M_z]` (body frame) acts on the section at
    ``x``; its virtual work is :math:`\delta q^T P F` with
    :math:`P = [N_u; N_v; N_w; N_{rx}; N_{ry}; N_{rz}]^T(x)`, the interpolation rows of
    :func:`interpolate` (My works on the section rotation ry, Mz on rz). Since the
    interpolation reproduces rigid motions exactly, the nodal loads have the same resultant
    force and moment as F about every point.

    Returns
    -------
    ndarray, shape (6n, 6)
        Nodal load vector is ``P @ F``.

    """
    xv = np.asarray(x, dtype=float)
    if xv.ndim != 0:
        raise ValueError(f'x has shape {xv.shape}; expected a scalar station [m]')
    rows = interpolate(nodes_x, float(xv), model, props)
    return np.vstack([rows[k][0] for k in ('u', 'v', 'w', 'rx', 'ry', 'rz')]).T


def distributed_mass_matrix(nodes_x, line_density, model: str = 'euler',
                            props: BeamProperties | None = None) -> np.ndarray:
    r"""
    Consistent translational mass of a line density λ(x) constant per element.

    .. math:: M_\lambda = \sum_e \int_e \lambda_e\,(N_u^T N_u + N_v^T N_v + N_w^T N_w)\,dx

    with the element's own shape functions (no rotary or torsional inertia). For a uniform
    acceleration field a (rigid translation ``T[:, j]`` of :func:`dofs.rigid_shapes`),
    ``M_λ @ T[:, j] * a`` are the consistent nodal loads of the distributed force λ a, e.g.
    buoyancy of the displaced fluid with λ = ρ_w A(x) and a = g.

    Parameters
    ----------
    nodes_x : array_like, shape (n,)
        Node stations [m].
    line_density : array_like, shape (n - 1,)
        λ per element [kg/m], finite and >= 0.
    model : {'euler', 'timoshenko'}
        Beam theory.
    props : BeamProperties, optional
        Needed for Timoshenko (shape functions depend on Φ).

    Returns
    -------
    ndarray, shape (6n, 6n)
        Symmetric positive semidefinite.

    """
    model = _check_model(model)
    x = _check_nodes(nodes_x)
    n = x.size
    props = _check_props(props, n - 1, model, needed=(model == 'timoshenko'))
    lam = np.asarray(line_density, dtype=float)
    if lam.shape != (n - 1,):
        raise ValueError(f'line_density has shape {lam.shape}; expected ({n - 1},), one value '
                         f'per element')
    if not np.all(np.isfinite(lam)) or np.any(lam < 0.0):
        raise ValueError(f'line_density = {lam}; expected finite values >= 0 [kg/m]')
    out = np.zeros((NDOF_NODE * n, NDOF_NODE * n))
    h = np.diff(x)
    bar_m = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    for e in range(n - 1):
        L = float(h[e])
        me = np.zeros((12, 12))
        me[np.ix_(_AXIAL, _AXIAL)] = lam[e] * L * bar_m
        for idx, sgn, EI, GA in (
                (_XY, _S_XY, None if props is None else props.EIz[e],
                 None if props is None else props.GAz[e]),
                (_XZ, _S_XZ, None if props is None else props.EIy[e],
                 None if props is None else props.GAy[e])):
            _, m = _plane_matrices(L, 1.0 if EI is None else EI, GA, lam[e], 0.0, model)
            me[np.ix_(idx, idx)] = np.outer(sgn, sgn) * m
        d = _element_dofs(e)
        out[np.ix_(d, d)] += me
    return 0.5 * (out + out.T)


# --------------------------------------------------------------------------------------------
# rigid-body mass properties
# --------------------------------------------------------------------------------------------

def _check_square(M, nodes_x) -> tuple[np.ndarray, np.ndarray]:
    x = _check_nodes(nodes_x)
    A = np.asarray(M, dtype=float)
    nd = NDOF_NODE * x.size
    if A.shape != (nd, nd):
        raise ValueError(f'M has shape {A.shape}; expected ({nd}, {nd}) for {x.size} nodes')
    return A, x


def total_mass(M, nodes_x) -> float:
    """
    Total translational mass :math:`t^T M t` for the unit rigid translations [kg].

    The mean over surge, sway and heave (equal for matrices from :func:`assemble`), so
    lumped masses count.
    """
    A, x = _check_square(M, nodes_x)
    T = rigid_shapes(x)[:, :3]
    return float(np.trace(T.T @ A @ T) / 3.0)


def rigid_mass_properties(M, nodes_x) -> tuple[float, float, np.ndarray]:
    r"""
    Mass, centre of mass and inertia tensor of the undeformed body from M.

    With the rigid shapes T of :func:`dofs.rigid_shapes` about the origin, the 6×6 rigid
    mass :math:`M_{rr} = T^T M T` has :math:`M_{rr}[1, 5] = -M_{rr}[2, 4] = m\,x_{cg}`. The
    inertia is the rotational block of :math:`T_c^T M T_c` with the shapes about
    :math:`(x_{cg}, 0, 0)`, so element rotary inertia (if assembled), torsional polar mass and
    lumped masses and inertias all count.

    Returns
    -------
    mass : float
        [kg]
    x_cg : float
        Centre of mass on the x axis [m].
    inertia : ndarray, shape (3, 3)
        Inertia tensor about the centre of mass, body axes [kg·m²].

    """
    A, x = _check_square(M, nodes_x)
    T = rigid_shapes(x)
    mrr = T.T @ A @ T
    m = float(np.trace(mrr[:3, :3]) / 3.0)
    if not m > 0.0:
        raise ValueError(f'total mass from M = {m!r}; expected > 0')
    x_cg = 0.5 * (mrr[1, 5] - mrr[2, 4]) / m
    Tc = rigid_shapes(x, origin_x=x_cg)
    inertia = (Tc.T @ A @ Tc)[3:, 3:]
    return m, float(x_cg), 0.5 * (inertia + inertia.T)


def mass_properties(M, nodes_x, origin_x: float = 0.0) -> tuple[float, np.ndarray, np.ndarray]:
    r"""
    Mass, centre of gravity and inertia about it, from M projected on the rigid shapes.

    With T the rigid shapes about :math:`o = (x_o, 0, 0)`, :math:`T^T M T` has Fossen's
    (2011, eq. 3.44) form :math:`[[m I, -m S(r_g)], [m S(r_g), I_o]]`; r_g is read from the
    off-diagonal block (averaged over its two occurrences) and the inertia moved to the
    centre of gravity by the parallel-axis theorem,
    :math:`I_g = I_o - m (|r_g|^2 I - r_g r_g^T)`. Unlike :func:`rigid_mass_properties`
    this sees masses off the axis (:class:`LumpedMass` ``z``).

    Returns
    -------
    mass : float
        [kg]
    r_g : ndarray, shape (3,)
        Centre of gravity relative to ``(origin_x, 0, 0)`` [m].
    inertia : ndarray, shape (3, 3)
        About the centre of gravity, body axes [kg·m²].

    """
    A, x = _check_square(M, nodes_x)
    mrr = rigid_shapes(x, origin_x=origin_x).T @ A @ rigid_shapes(x, origin_x=origin_x)
    m = float(np.trace(mrr[:3, :3]) / 3.0)
    if not m > 0.0:
        raise ValueError(f'total mass from M = {m!r}; expected > 0')
    r = np.array([mrr[1, 5] - mrr[2, 4], mrr[2, 3] - mrr[0, 5], mrr[0, 4] - mrr[1, 3]]) / (2 * m)
    io = 0.5 * (mrr[3:, 3:] + mrr[3:, 3:].T)
    return m, r, io - m * (float(r @ r) * np.eye(3) - np.outer(r, r))

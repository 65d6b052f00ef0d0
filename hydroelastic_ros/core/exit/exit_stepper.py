"""
Water exit and entry: the coupled stepper in the family's fixed coordinates (doc/exit.md).

Coordinates. The family (:mod:`..modal.family`) gives u = Φ z with Φ = [T, Φ_d] fixed for all s.
The run keeps the six rigid coordinates as the large motion of the body frame ``base_link``
(pose p, q; body velocity ν) and the retained dry elastic coordinates η (``max_modes`` /
``max_mode_frequency_hz`` applied to the dry frequencies). With v = [ν, η̇] the kinetic
energy of body and fluid is ½ vᵀ B(s) v, B = M_q + A_q(s), including the rigid–elastic
coupling blocks of A_q (the dry modes are M- but not A-orthogonal to the rigid shapes, so the
frame is the structural mean axis, not the wet one).

Equations, with π = B(s) v the generalized momentum and s = s(p, q) (:mod:`.immersion`):

    π̇ + G(v, π) + K_q z + C(s) v = F(p, q, v) + Λ,
    G = [ω × π₁; ω × π₂ + v₁ × π₁; 0]       (Kirchhoff's terms: vᵀG = 0)

``momentum`` (von Kármán): Λ = 0, so dE/dt = vᵀF − vᵀCv − ½ vᵀȦv (E = ½vᵀBv + ½zᵀKz);
``lagrange``: Λ = ½ (vᵀ A′(s) v) ∇s, ∇s the body-frame gradient of s (ṡ = ∇s·ν), so
dE/dt = vᵀF − vᵀCv. F holds the command (consistent nodal loads at the thrust point),
weight, buoyancy of the wetted volume (rigid rows from the displaced mass and centre of
buoyancy at s; elastic rows from the wetted line density) and the hull loads of
:mod:`..loads.vehicle_loads` on the wetted load points only (strips weighted by their wetted
length, the hull-lift station and fins when below the waterline).

Schemes. (1) While the axis is entirely below the surface (s = 1) or entirely above it
(s = 0) over a step, s is constant and the step is today's :class:`..dynamics.stepper.Stepper`
(RKMK4 rigid body, exact ZOH modes) on the family's end fraction, in that fraction's wet modes Y
(all n_e of them on the retained coordinates, so the change of coordinates is exact):
η_w = YᵀB η, the frame moved by the rigid part of Y η (the wet mean axis). (2) Otherwise,
implicit midpoint in the fixed coordinates, the discrete momentum balance

    B(s₁) v₁ − B(s₀) v₀ = dt [F − G − K z_m − C v_m + Λ]_m,   z₁ = z₀ + dt v_m,

pose by the exponential map of the midpoint velocity. K and C enter linearly (the matrix
B(s₁) + dt²/4 K + dt/2 C of the iteration): unconditionally stable for every elastic mode, and
an undamped mode keeps its amplitude (its frequency is low by (ωdt)²/12). The discrete energy
balance is exact for the stiffness and the Kirchhoff terms; the rate term gives exactly
ΔE = −½ v₀ᵀ ΔB v₁ per step under ``momentum``; under ``lagrange`` Λ = ½ v₀ᵀ(ΔB/Δs)v₁ ∇s_m
cancels it to O(dt³) per step (exactly for a translation). The nonlinear terms are converged
to 1e-13 by a Newton-like iteration on the residual of those equations, v ← v + M⁻¹ r(v), M
the iteration matrix at the first iterate minus dt/2 × the hull loads' (approximate)
Jacobian, one LU per step: its fixed point is the plain iteration's, r(v) = 0, and the
velocity-squared drag, the stiffest nonlinearity at speed, no longer sets the contraction
(what remains: |ω|dt and |A′| ṡ dt / |B|, largest at the tail disk).

Damping: C(s) = (1 − s) C₀ + s C₁, C_e the modal damping 2ζω of the end fraction's modes
(C₀ = diag(2ζω_d) in the dry coordinates, C₁ = B₁Y₁ diag(2ζω₁) Y₁ᵀB₁), so each end path
applies exactly the damping of the midpoint scheme at that end.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import math

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack

from .immersion import fraction_of_axis, Immersion, PchipTable
from ..dynamics.blas import built_with_one_blas_thread
from ..dynamics.config import check_station, resolve_body_limits, RunConfig
from ..dynamics.rigid import _qmul_exp
from ..dynamics.runner import Runner
from ..dynamics.state import Outputs, row_layout, State
from ..dynamics.stepper import quaternion_from_rpy, rotation_matrix, select_modes, Stepper
from ..loads.vehicle_loads import VehicleLoads
from ..modal.beam import distributed_mass_matrix, interpolate, point_load_matrix
from ..modal.dofs import rigid_shapes

FORCE_MODELS = ('lagrange', 'momentum')
#: The default force model (doc/exit.md §3 gives the reasons).
DEFAULT_FORCE_MODEL = 'lagrange'
_TOL = 1e-13
_MAX_ITER = 40


def _rot(qx: float, qy: float, qz: float, qw: float) -> tuple:
    """Return the 9 entries (row major) of :func:`..dynamics.stepper.rotation_matrix`, as floats."""  # noqa: E501
    return (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw),
            2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw),
            2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy))


def _unit(q) -> tuple[float, float, float, float]:
    """Return the quaternion ``q`` divided by its norm, as four floats."""
    qx, qy, qz, qw = (float(c) for c in q)
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    return qx / n, qy / n, qz / n, qw / n


def _lu_solve(lu, b: np.ndarray) -> np.ndarray:
    """Solve with the factors of :func:`scipy.linalg.lapack.dgetrf` (``(lu, piv)``)."""
    x, _ = lapack.dgetrs(lu[0], lu[1], b)
    return x


def end_modes(K: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    All elastic modes of (K, B) on the retained coordinates: (Y (n, n_e), ω (n_e,)).

    K vanishes on the six rigid coordinates, so the six lowest eigenpairs are the rigid
    motions; the others are B-orthogonal to the unit rigid coordinates (the round-off part is
    projected out), normalised YᵀBY = I, sign such that the largest elastic entry is positive.
    """
    lam, vec = sla.eigh(K, B)
    Y, lam = vec[:, 6:], lam[6:]
    E = np.eye(B.shape[0])[:, :6]
    Y = Y - E @ np.linalg.solve(E.T @ B @ E, E.T @ B @ Y)
    Y = Y / np.sqrt(np.einsum('ij,ij->j', Y, B @ Y))
    for j in range(Y.shape[1]):
        big = int(np.argmax(np.abs(Y[6:, j]))) + 6
        if Y[big, j] < 0:
            Y[:, j] = -Y[:, j]
    return Y, np.sqrt(np.maximum(lam, 0.0))


@dataclass(frozen=True)
class EndBasis:
    """
    A single basis (duck-typed as :class:`~...io.files.basis.Basis`) at an end fraction.

    The wet modes are all the elastic modes of (K_q, M_q + A_q(s)) on the retained
    coordinates (:func:`end_modes`), as FE shapes Φ y. ``added_mass_matrix`` is the FE matrix
    whose projection on the family's coordinates is A_q(s) (M Φ M_q⁻¹ A_q M_q⁻¹ Φᵀ M); it
    only feeds the stepper's static tip correction, which the exit stepper does not output.
    """

    nodes_x: np.ndarray
    beam_model: str
    props: object
    mass_matrix: np.ndarray
    added_mass_matrix: np.ndarray
    wet_freq_hz: np.ndarray
    wet_names: np.ndarray
    wet_shapes: np.ndarray
    rigid_added_mass: np.ndarray
    displaced_line_density: np.ndarray
    displaced_mass_kg: float
    centre_of_buoyancy_m: np.ndarray
    mass_kg: float
    inertia_kgm2: np.ndarray
    centre_of_gravity_m: np.ndarray
    x_tail_m: float
    x_nose_m: float
    hydrodynamics: object


class _End:
    """One end fraction's exact path: its stepper and the change of coordinates."""

    def __init__(self, family, index: int, cols, Kq, Mq, config: RunConfig, names,
                 viscous: bool):
        f = family
        Aq = np.asarray(f.added_mass_q, dtype=float)[index]
        B = Mq + Aq[np.ix_(cols, cols)]
        Y, omega = end_modes(Kq, B)
        self.Y, self.omega, self.B = Y, omega, B
        self.YtB_e = (Y.T @ B)[:, 6:]
        self.Y_r = np.ascontiguousarray(Y[:6])
        self.Y_e = np.ascontiguousarray(Y[6:])
        Phi_all = np.asarray(f.coordinate_shapes, dtype=float)
        M = np.asarray(f.mass_matrix, dtype=float)
        Mq_all = np.asarray(f.mass_q, dtype=float)
        G = np.linalg.solve(Mq_all, Phi_all.T @ M)                 # M_q⁻¹ Φᵀ M
        A_fe = G.T @ Aq @ G
        wet = index != 0
        # names: the dominant dry coordinate of each mode
        labels = [str(names[int(np.argmax(np.abs(Y[6:, j])))]) for j in range(Y.shape[1])]
        self.basis = EndBasis(
            nodes_x=np.asarray(f.nodes_x, dtype=float), beam_model=f.beam_model, props=f.props,
            mass_matrix=M, added_mass_matrix=A_fe, wet_freq_hz=omega / (2 * np.pi),
            wet_names=np.array(labels),
            wet_shapes=np.asarray(f.coordinate_shapes, dtype=float)[:, cols] @ Y,
            rigid_added_mass=np.asarray(f.rigid_added_mass, dtype=float)[index],
            displaced_line_density=np.asarray(f.displaced_line_density, dtype=float)[index],
            displaced_mass_kg=float(f.displaced_mass_kg[index]),
            centre_of_buoyancy_m=np.asarray(f.centre_of_buoyancy_m, dtype=float)[index],
            mass_kg=float(f.mass_kg), inertia_kgm2=np.asarray(f.inertia_kgm2, dtype=float),
            centre_of_gravity_m=np.asarray(f.centre_of_gravity_m, dtype=float),
            x_tail_m=float(f.x_tail_m), x_nose_m=float(f.x_nose_m),
            hydrodynamics=getattr(f, 'hydrodynamics', None) if wet and viscous else None)
        self.stepper = Stepper(self.basis, replace(config, max_modes=0,
                                                   max_mode_frequency_hz=0.0))
        zeta = self.stepper.zeta
        BY = B @ Y
        self.C = BY @ np.diag(2 * zeta * omega) @ BY.T

    def to_end(self, st: State) -> State:
        """Return the state in this end's wet modes and wet mean axis."""
        b = self.YtB_e @ st.eta
        bd = self.YtB_e @ st.eta_dot
        r = self.Y_r @ b
        rd = self.Y_r @ bd
        qx, qy, qz, qw = np.asarray(st.q, dtype=float).tolist()
        qw_ = np.array(_qmul_exp(qx, qy, qz, qw, -r[3], -r[4], -r[5]))
        p = st.p - rotation_matrix(qw_) @ r[0:3]
        return State(step=st.step, p=p, q=qw_, nu=st.nu - rd, eta=b, eta_dot=bd)

    def from_end(self, ws: State) -> State:
        """Return the state back in the fixed coordinates and the structural frame."""
        r = self.Y_r @ ws.eta
        rd = self.Y_r @ ws.eta_dot
        qx, qy, qz, qw = np.asarray(ws.q, dtype=float).tolist()
        q = np.array(_qmul_exp(qx, qy, qz, qw, r[3], r[4], r[5]))
        p = ws.p + rotation_matrix(ws.q) @ r[0:3]
        return State(step=ws.step, p=p, q=q, nu=ws.nu + rd, eta=self.Y_e @ ws.eta,
                     eta_dot=self.Y_e @ ws.eta_dot)


_FIELDS = ('p', 'q', 'nu', 'eta', 'eta_dot')


def _same(a: State, b: State) -> bool:
    return a is b or (a.step == b.step and
                      all(np.array_equal(getattr(a, k), getattr(b, k)) for k in _FIELDS))


class ExitStepper:
    """
    Stepper of a body crossing the free surface, on a basis family (module docstring).

    Parameters
    ----------
    family : hydroelastic_ros.io.files.family.Family (duck-typed: core does not import io)
    config : RunConfig
    force_model : 'lagrange' or 'momentum', optional
        Default ``config.exit_force_model``.
    free_surface_z : float, optional
        World height of the free surface (m); default ``config.free_surface_z``.
    initial_velocity : sequence of 6 floats, optional
        Body-frame velocity at step 0 (m/s, rad/s); default ``config.initial_velocity``.
    viscous : bool
        Apply the family's hull loads (False: potential flow only, for the energy checks).
    exact_ends : bool
        Use the exact paths at s = 0 and s = 1 (False: the midpoint scheme everywhere).

    """

    @built_with_one_blas_thread
    def __init__(self, family, config: RunConfig, *, force_model: str | None = None,
                 free_surface_z: float | None = None, initial_velocity=None,
                 viscous: bool = True, exact_ends: bool = True):
        force_model = config.exit_force_model if force_model is None else force_model
        free_surface_z = config.free_surface_z if free_surface_z is None else free_surface_z
        initial_velocity = (config.initial_velocity if initial_velocity is None
                            else initial_velocity)
        if force_model not in FORCE_MODELS:
            raise ValueError(f'exit_force_model: {force_model!r}, expected one of '
                             f'{", ".join(FORCE_MODELS)}')
        f = family
        s = np.asarray(f.wetted_fraction, dtype=float)
        if s.ndim != 1 or s.size < 2 or np.any(np.diff(s) <= 0) or s[0] != 0 or s[-1] != 1:
            raise ValueError('basis family: wetted_fraction must increase strictly from 0 to 1')
        self.family = f
        self.basis = f
        self.force_model = force_model
        self.lagrange = force_model == 'lagrange'
        self.free_surface_z = float(free_surface_z)
        iv = np.asarray(initial_velocity, dtype=float)
        if iv.shape != (6,) or not np.all(np.isfinite(iv)):
            raise ValueError(f'initial_velocity: expected 6 finite values, got {iv.tolist()}')
        self.initial_velocity = iv
        self._config = None
        self.config = config
        config = self.config
        self.dt = config.dt
        x = np.asarray(f.nodes_x, dtype=float)
        self.station_x = x
        self.x_tail, self.x_nose = float(f.x_tail_m), float(f.x_nose_m)
        self.length = self.x_nose - self.x_tail
        dry = np.asarray(f.dry_freq_hz, dtype=float)
        keep = select_modes(dry, max_modes=config.max_modes,
                            max_frequency_hz=config.max_mode_frequency_hz)
        if keep.size == 0:
            raise ValueError('basis family: no elastic coordinate is retained (raise '
                             'max_mode_frequency_hz or max_modes)')
        cols = np.concatenate([np.arange(6), 6 + keep]).astype(int)
        self.mode_index = keep
        names = np.asarray(f.coordinate_names)
        self.mode_names = tuple(str(nm) for nm in names[6 + keep])
        self.cols = cols
        n = cols.size
        self.n = n
        self._ne = n - 6
        self.n_modes = self._ne
        Phi = np.asarray(f.coordinate_shapes, dtype=float)[:, cols]
        self.Phi = Phi
        self.Mq = np.asarray(f.mass_q, dtype=float)[np.ix_(cols, cols)]
        Kq = np.asarray(f.stiffness_q, dtype=float)[np.ix_(cols, cols)]
        Kq[:6, :] = 0.0
        Kq[:, :6] = 0.0
        self.Kq = Kq
        self.omega_dry = 2 * np.pi * dry[keep]
        self.omega = self.omega_dry       # the highest the run sees (wet ones are lower)
        # the exact end paths (their steppers check modal_damping_ratios)
        self.ends = tuple(_End(f, i, cols, Kq, self.Mq, config, names[6 + keep], viscous)
                          for i in (0, s.size - 1))
        self.exact_ends = bool(exact_ends)
        self.zeta = self.ends[1].stepper.zeta
        self.C0, self.C1 = self.ends[0].C, self.ends[1].C
        # per-fraction tables: A_q (n, n), buoyancy on the elastic rows per unit g_b (n_e, 3),
        # displaced mass, centre of buoyancy (3), wet frequencies (k)
        Aq = np.asarray(f.added_mass_q, dtype=float)[:, cols][:, :, cols]
        T3 = rigid_shapes(x, 0.0)[:, :3]
        ld = np.asarray(f.displaced_line_density, dtype=float)
        Pe = Phi[:, 6:]
        buoy = np.stack([Pe.T @ (distributed_mass_matrix(x, ld[i], f.beam_model, f.props) @ T3)
                         for i in range(s.size)])
        wet = np.asarray(f.wet_freq_hz, dtype=float)
        self.wet_names = tuple(str(w) for w in f.wet_names)
        # three tables: A_q (needed at s₁), the buoyancy data (at s_m), the wet frequencies
        # (outputs only); PCHIP is entry by entry, so the split changes no number
        self.table_A = PchipTable(s, Aq.reshape(s.size, -1))
        # the elastic rows of weight minus buoyancy per unit g_b, E(s) = W_e − buoy(s): PCHIP
        # commutes with c − y (its slopes come from differences), so that is the same curve
        self.weight_e = Pe.T @ (np.asarray(f.mass_matrix, dtype=float) @ T3)   # (n_e, 3)
        self.table_b = PchipTable(s, np.hstack([
            (self.weight_e[None] - buoy).reshape(s.size, -1),
            np.asarray(f.displaced_mass_kg, dtype=float)[:, None],
            np.asarray(f.centre_of_buoyancy_m, dtype=float)]))
        self.table_w = PchipTable(s, wet)
        self._cache_A = (math.nan, None)
        self._cache_b = (math.nan, None)
        self.fractions = s
        # the midpoint step's constant parts: C(s) = C₀ + s (C₁ − C₀), both symmetric
        # (symmetrised against the round-off of BY diag BYᵀ), so the iteration matrix
        # B(s₁) + dt²/4 K + dt/2 C(s_m) is symmetric positive definite (Cholesky)
        self.C0 = 0.5 * (self.C0 + self.C0.T)
        self.C1 = 0.5 * (self.C1 + self.C1.T)
        dt = self.dt
        self._dC = self.C1 - self.C0
        self._lhs0 = self.Mq + (0.25 * dt * dt) * Kq + (0.5 * dt) * self.C0
        self._base_M = self.Mq - (0.25 * dt * dt) * Kq - (0.5 * dt) * self.C0
        self._base_K = np.ascontiguousarray(dt * Kq[:, 6:])
        self.mass = float(f.mass_kg)
        self.r_g = np.asarray(f.centre_of_gravity_m, dtype=float)
        self._r_g = tuple(float(c) for c in self.r_g)
        rho = float(f.density_kg_m3)
        self.r_max = float(np.sqrt(ld[-1].max() / (rho * np.pi))) if ld[-1].size else 0.0
        self.thrust_x = check_station('thrust_point_x', self.x_tail if config.thrust_point_x
                                      is None else config.thrust_point_x, x)
        P = point_load_matrix(x, self.thrust_x, f.beam_model, f.props)
        self.G_cmd = Phi.T @ P                                                  # (n, 6)
        self.tip_x = None
        self.set_tip_station(self.x_nose if config.tip_station_x is None
                             else config.tip_station_x)
        hydro = getattr(f, 'hydrodynamics', None)
        self.loads = None
        if viscous and hydro is not None:
            self.loads = VehicleLoads(hydro, x, f.beam_model, f.props, Pe)
            self._init_hull_matrices(self.loads)
        #: No compiled path: the water-exit stepper runs in Python (core/dynamics/stepping.py)
        self.compiled = None
        self._twin = None                # (fixed State, end index, end State)
        self.last_rate_work = 0.0        # −½ v₀ᵀ ΔB v₁ of the last midpoint step (J)
        self.last_path = 'midpoint'
        self.last_iterations = 0

    # ------------------------------------------------------------------ configuration
    @property
    def config(self) -> RunConfig:
        """Return the run configuration, body limits resolved (as :class:`.Stepper`)."""
        return self._config

    @config.setter
    def config(self, cfg: RunConfig) -> None:
        x = np.asarray(self.family.nodes_x, dtype=float)
        self._config = resolve_body_limits(cfg, float(self.family.mass_kg), float(x[-1] - x[0]))
        self._vc = tuple(float(c) for c in self._config.current_velocity)
        for e in getattr(self, 'ends', ()):
            e.stepper.config = replace(self._config, max_modes=0, max_mode_frequency_hz=0.0)

    def set_tip_station(self, x_tip: float) -> None:
        """Move the tip-deflection station (body x, m)."""
        f = self.family
        x = np.asarray(f.nodes_x, dtype=float)
        self.tip_x = check_station('tip_station_x', x_tip, x)
        it = interpolate(x, np.array([self.tip_x]), f.beam_model, f.props)
        self.tip_rows = np.vstack([it['u'][0], it['v'][0], it['w'][0]]) @ self.Phi[:, 6:]

    # ------------------------------------------------------------------ tables
    def _A_at(self, s: float) -> np.ndarray:
        """A_q(s) (n, n), the last value kept (the next step starts where this one ended)."""
        key, A = self._cache_A
        if s != key:
            A = self.table_A.value(s).reshape(self.n, self.n)
            A.setflags(write=False)                 # shared: the cache must not be changed
            self._cache_A = (s, A)
        return A

    def _b_at(self, s: float) -> np.ndarray:
        """Buoyancy data at s, flat: E(s) (n_e × 3, weight − buoyancy), displaced mass, centre."""
        key, b = self._cache_b
        if s != key:
            b = self.table_b.value(s)
            b.setflags(write=False)
            self._cache_b = (s, b)
        return b

    def tables(self, s: float):
        """(A_q, dA_q/ds, buoyancy rows (n_e, 3), displaced mass, centre of buoyancy, wet Hz)."""
        n, ne = self.n, self._ne
        b = self._b_at(s)
        return (self._A_at(s), self.table_A.derivative(s).reshape(n, n),
                self.weight_e - b[:3 * ne].reshape(ne, 3), float(b[3 * ne]), b[3 * ne + 1:],
                self.table_w.value(s))

    def mass_matrix(self, s: float) -> np.ndarray:
        """B(s) = M_q + A_q(s) on the retained coordinates."""
        return self.Mq + self._A_at(s)

    def damping_matrix(self, s: float) -> np.ndarray:
        """C(s) = (1 − s) C₀ + s C₁ (module docstring)."""
        return (1.0 - s) * self.C0 + s * self.C1

    def _fraction(self, pz: float, qx: float, qy: float, qz: float, qw: float) -> tuple:
        """(s_raw, s, x_w, gradient, nose_first) of the height ``pz`` and attitude (floats)."""
        n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
        return fraction_of_axis(pz, 2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw),
                                1 - 2 * (qx * qx + qy * qy), self.x_tail, self.x_nose,
                                self.free_surface_z)

    def immersion(self, p, q) -> Immersion:
        """Return the wetted fraction of the pose (p, q) (:func:`.immersion.wetted_fraction`)."""
        qx, qy, qz, qw = (float(c) for c in q)
        s_raw, s, xw, grad, nose_first = self._fraction(float(p[2]), qx, qy, qz, qw)
        n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        c = 2 * (qx * qz - qy * qw) / (n * n)
        sa = abs(c)
        band = (math.inf if sa == 0.0 else
                self.r_max * math.sqrt(max(1.0 - sa * sa, 0.0)) / sa / self.length)
        return Immersion(s_raw=float(s_raw), s=float(s), x_waterline=float(xw),
                         gradient=np.array(grad), oblique_band=float(band),
                         nose_first=nose_first)

    def wet_frequencies(self, s: float) -> np.ndarray:
        """Return the family's wet frequencies (Hz, ``wet_names`` order) at ``s``, C¹ in s."""
        return self.table_w.value(s)

    # ------------------------------------------------------------------ loads
    def _init_hull_matrices(self, L: VehicleLoads) -> None:
        """
        Derive the hull loads' linear maps on v = [ν, η̇] from :class:`.VehicleLoads`.

        ``_hull_W`` (6 + n_e, n_rows): the rigid resultant about the origin and the
        generalized force of the load-point forces, :meth:`.VehicleLoads.resultant` and
        ``rowsᵀ`` of unit forces (both are linear in f). ``_hull_H`` (n_rows, n): ∂V/∂v of the
        relative velocities, :meth:`.VehicleLoads.relative_velocity` of unit velocities
        (affine in v, the current only offsets it). By virtual work W = Hᵀ on every row that
        carries a force.
        """
        nr = L.n_rows
        self._hull_W = np.ascontiguousarray(np.vstack([L.resultant(np.eye(nr)).T, L.rows_t]))
        rest = np.tile([0.0, 0.0, 0.0, 1.0], (6, 1))
        rigid = L.relative_velocity(rest, np.eye(6), np.zeros((6, nr)), (0.0, 0.0, 0.0))
        self._hull_H = np.ascontiguousarray(np.hstack([rigid.T, L.rows]))
        self._hull_last = None

    def _hull_jacobian(self) -> np.ndarray:
        """
        Return an approximate ∂[τ; gen]/∂v (n, n) of the hull loads at the last evaluation.

        W D H, with D the diagonal ∂f/∂V of :meth:`.VehicleLoads.force_slopes` (the strip
        drag, the hull lift; the normal-drag coupling and the fins left out). The
        iteration's matrix only has to be close to the Jacobian: the fixed point does not
        depend on it.
        """
        V, wet = self._hull_last
        D = self.loads.force_slopes(V, wet)[0]
        return (self._hull_W * D) @ self._hull_H

    def _hull_loads(self, q, v, x_w: float) -> np.ndarray:
        """[τ (6), gen (n_e)] of the hull loads (:meth:`hull_loads`), kept for the Jacobian."""
        F, _ = self.hull_loads(q, v, x_w, keep=True)
        return F

    def hull_loads(self, q, v, x_w: float, *, keep: bool = False) -> tuple:
        """
        Hull loads of :mod:`..loads.vehicle_loads` on the wetted load points: ([τ; gen], f).

        The loads of :meth:`.VehicleLoads.point_forces` (cross-flow and axial drag per strip,
        hull lift, fins) at attitude ``q`` (4 floats), velocity ``v`` = [ν, η̇], each point's
        coefficient weighted by its share below the waterline station ``x_w``
        (:meth:`.VehicleLoads.wetted_share`): the rigid resultant τ and the generalized force
        on the elastic coordinates (n = 6 + n_e, ``_hull_W @ f``), and the load-point forces
        f (n_rows,) in the order of :attr:`.VehicleLoads.rows`.
        """
        L = self.loads
        v = np.asarray(v, dtype=float)
        e = L.rows @ v[6:]
        wet = L.wetted_share(x_w)
        V = L.relative_velocity(np.asarray(q, dtype=float), v[:6], e, self._vc)
        f = L.forces_of_velocity(V, wet)[0]
        if keep:
            self._hull_last = (V, wet)
        return self._hull_W @ f, f

    def _external(self, q, r2, s: float, x_w: float, v, wrench_gen) -> np.ndarray:
        """
        F: command, weight, buoyancy, hull loads (all rows).

        ``q`` the attitude (4 floats), ``r2`` the third row of its R (world z of the body
        axes, 3 floats), ``s`` and ``x_w`` its wetted fraction and waterline station.
        """
        F, rigid = self._external_parts(q, r2, s, x_w, v, wrench_gen)
        F[0:6] += rigid
        return F

    def _external_parts(self, q, r2, s: float, x_w: float, v, wrench_gen) -> tuple:
        """(F without the rigid rows of weight and buoyancy, those six as a float list)."""
        if self.loads is not None and s > 0.0:
            F = wrench_gen + self._hull_loads(q, v, x_w)
        else:
            F = wrench_gen.copy()
        if not self.config.gravity_mps2 > 0:
            return F, [0.0] * 6
        grav_e, rigid = self._gravity_parts(r2, s)
        F[6:] += grav_e
        return F, rigid

    def _gravity_parts(self, r2, s: float) -> tuple:
        """Weight and buoyancy at s: (elastic rows (n_e,), the six rigid rows as a list)."""
        g = self.config.gravity_mps2
        ne = self._ne
        b = self._b_at(s)
        m_disp, rbx, rby, rbz = b[3 * ne:].tolist()
        gx, gy, gz = -g * r2[0], -g * r2[1], -g * r2[2]           # Rᵀ (0, 0, −g)
        m = self.mass
        rgx, rgy, rgz = self._r_g
        Wx, Wy, Wz = m * gx, m * gy, m * gz
        Bx, By, Bz = -m_disp * gx, -m_disp * gy, -m_disp * gz
        return (b[:3 * ne].reshape(ne, 3) @ np.array((gx, gy, gz)),
                [Wx + Bx, Wy + By, Wz + Bz,
                 (rgy * Wz - rgz * Wy) + (rby * Bz - rbz * By),
                 (rgz * Wx - rgx * Wz) + (rbz * Bx - rbx * Bz),
                 (rgx * Wy - rgy * Wx) + (rbx * By - rby * Bx)])

    def generalized_force(self, state: State, wrench) -> np.ndarray:
        """External generalized force on the elastic coordinates at ``state`` (n_e,)."""
        q = _unit(state.q)
        imm = self.immersion(state.p, q)
        v = np.concatenate([state.nu, state.eta_dot])
        F = self._external(q, _rot(*q)[6:], imm.s, imm.x_waterline, v,
                           self.G_cmd @ np.asarray(wrench, dtype=float))
        return F[6:]

    # ------------------------------------------------------------------ state
    def initial_state(self) -> State:
        """Return the configured pose and ``initial_velocity``, elastic coordinates static."""
        c = self.config
        q0 = quaternion_from_rpy(*np.radians(np.asarray(c.initial_rpy_deg, dtype=float)))
        p0 = np.array(c.initial_position, dtype=float)
        nu0 = self.initial_velocity.copy()
        imm = self.immersion(p0, q0)
        B = self.mass_matrix(imm.s)
        v = np.concatenate([nu0, np.zeros(self._ne)])
        qf = tuple(float(c) for c in q0)
        F = self._external(qf, _rot(*qf)[6:], imm.s, imm.x_waterline, v, np.zeros(self.n))
        # quasi-static: elastic accelerations zero, rigid ones from the rigid rows
        a = np.linalg.solve(B[:6, :6], F[:6])
        eta0 = np.linalg.solve(self.Kq[6:, 6:], F[6:] - B[6:, :6] @ a)
        return State(step=0, p=p0, q=q0, nu=nu0, eta=eta0, eta_dot=np.zeros(self._ne))

    def energy(self, state: State) -> dict:
        """Body kinetic ½vᵀM_qv, fluid kinetic ½vᵀA_qv, strain ½ηᵀKη, gravity m g z (J)."""
        s = self.immersion(state.p, state.q).s
        A = self._A_at(s)
        v = np.concatenate([state.nu, state.eta_dot])
        z = np.concatenate([np.zeros(6), state.eta])
        return {'body_kinetic': 0.5 * v @ self.Mq @ v, 'fluid_kinetic': 0.5 * v @ A @ v,
                'strain': 0.5 * z @ self.Kq @ z,
                'gravity': self.mass * self.config.gravity_mps2 * float(state.p[2])}

    # ------------------------------------------------------------------ stepping
    def _end_of(self, imm: Immersion) -> int | None:
        """0 or 1 when the axis is entirely above or below the surface, else None."""
        if not self.exact_ends:
            return None
        if imm.s_raw >= 1.0:
            return 1
        if imm.s_raw <= 0.0:
            return 0
        return None

    def _end_twin(self, state: State, j: int) -> State:
        tw = self._twin
        if tw is not None and tw[1] == j and _same(tw[0], state):
            return tw[2]
        return self.ends[j].to_end(state)

    def _margin_steps(self, state: State, j: int, limit: int) -> int:
        """
        Return how many steps, at most ``limit``, the body surely stays on end j.

        The clearance d of the axis from the surface (on the wet end the depth of its higher
        end point, on the dry end the height of its lower one) against a bound on how far an
        end point can move in a time t, 2 v t + a t², with v the speed of the origin plus |ω|
        times the farther end's station and a six g plus four times the command clamp's
        acceleration: the largest k with that bound below d at t = dt, 2 dt, ..., k dt. It is
        read off the positive root of a t² + 2 v t = d (then checked against the bound
        itself at k dt and (k + 1) dt), so its cost does not depend on d: a surface 1e7 m
        away costs what one 10 m away does.
        """
        limit = int(limit)
        qx, qy, qz, qw = _unit(state.q)
        r20 = 2 * (qx * qz - qy * qw)                  # world z of the body axis
        pz, zs = float(state.p[2]), self.free_surface_z
        zt = pz + r20 * self.x_tail - zs               # as fraction_of_axis forms them
        zn = pz + r20 * self.x_nose - zs
        depth = -max(zt, zn) if j == 1 else min(zt, zn)
        vmax = float(np.linalg.norm(state.nu[:3]) + np.linalg.norm(state.nu[3:]) *
                     max(abs(self.x_tail), abs(self.x_nose)))
        amax = 6.0 * 9.80665 + 4.0 * self.config.max_force_n / self.mass
        if limit <= 0 or not (depth > 0.0 and math.isfinite(depth) and math.isfinite(vmax)
                              and math.isfinite(amax)):
            return 0
        dt = self.dt

        def reached(k: int) -> bool:                   # the bound at t = k dt reaches d
            t = k * dt
            return 2.0 * vmax * t + amax * t * t >= depth

        if amax > 0.0:
            t_hit = depth / (vmax + math.sqrt(vmax * vmax + amax * depth))
        elif vmax > 0.0:
            t_hit = depth / (2.0 * vmax)
        else:
            return limit
        x = t_hit / dt
        if x >= limit + 1.0:                           # a whole step short of the limit
            return limit
        k = max(math.ceil(x) - 1, 0)
        while k > 0 and reached(k):                    # round-off of the root: a step or so
            k -= 1
        while k < limit and not reached(k + 1):
            k += 1
        return k

    def step(self, state: State, wrench) -> State:
        """Advance one step of ``dt`` with ``wrench`` held (module docstring: the schemes)."""
        imm0 = self.immersion(state.p, state.q)
        j = self._end_of(imm0)
        if j is not None:
            end = self.ends[j]
            ws = self._end_twin(state, j)
            w1 = end.stepper.step(ws, wrench)
            st1 = end.from_end(w1)
            if self._end_of(self.immersion(st1.p, st1.q)) == j:
                self._twin = (st1, j, w1)
                self.last_path = ('dry', 'wet')[j]
                return st1
        self._twin = None
        self.last_path = 'midpoint'
        return self._midpoint(state, np.asarray(wrench, dtype=float), imm0)

    def advance(self, state: State, wrench, n: int) -> State:
        """``n`` steps with the same held ``wrench`` (the same numbers as n calls of step)."""
        n = int(n)
        while n > 0:
            imm = self.immersion(state.p, state.q)
            j = self._end_of(imm)
            if j is not None and n > 1:
                k = self._margin_steps(state, j, n)
                if k > 1:
                    end = self.ends[j]
                    w1 = end.stepper.advance(self._end_twin(state, j), wrench, k)
                    state = end.from_end(w1)
                    self._twin = (state, j, w1)
                    self.last_path = ('dry', 'wet')[j]
                    n -= k
                    continue
            state = self.step(state, wrench)
            n -= 1
        return state

    def _lagrange_term(self, v0, v1, A0, A1, ds: float, dA_mid, grad) -> np.ndarray:
        """
        Λ on the rigid rows: ½ v₀ᵀ ΔA v₁ / (dt ∇s_m·ν_m) ∇s_m, a discrete gradient.

        Its work over the step, dt v_m·Λ, is exactly ½ v₀ᵀ ΔA v₁, the energy the momentum
        form loses, so energy is conserved to the fixed-point tolerance, including the steps
        that cross a clamp of s; dt ∇s_m·ν_m = Δs + O(dt³), so Λ → ½ vᵀA′v ∇s. Where that
        denominator is ill-conditioned (|dt ∇s·ν| < |Δs|/2, a turning point of s),
        ½ v₀ᵀ(ΔA/Δs)v₁ ∇s_m, and ½ v₀ᵀA′(s_m)v₁ ∇s_m when Δs vanishes.
        """
        rate = self.dt * float(grad @ (0.5 * (v0[:6] + v1[:6])))
        if abs(ds) > 1e-14 and abs(rate) >= 0.5 * abs(ds):
            return (0.5 * float(v0 @ (A1 - A0) @ v1) / rate) * grad
        dA = (A1 - A0) / ds if abs(ds) > 1e-14 else dA_mid
        return (0.5 * float(v0 @ dA @ v1)) * grad

    def rate_force(self, state0: State, state1: State) -> np.ndarray:
        """
        Return the added-mass rate force of a step, as the scheme applies it.

        −(A(s₁) − A(s₀)) v_m / dt, plus Λ under ``lagrange`` (all rows): the generalized
        force of the fluid beyond −A v̇, for a prescribed motion (the closed-form checks).
        """
        imm0 = self.immersion(state0.p, state0.q)
        imm1 = self.immersion(state1.p, state1.q)
        qx, qy, qz, qw = np.asarray(state0.q, dtype=float).tolist()
        v0 = np.concatenate([state0.nu, state0.eta_dot])
        v1 = np.concatenate([state1.nu, state1.eta_dot])
        wx, wy, wz = (0.5 * self.dt * (v0[3:6] + v1[3:6])).tolist()
        qm = np.array(_qmul_exp(qx, qy, qz, qw, 0.5 * wx, 0.5 * wy, 0.5 * wz))
        immm = self.immersion(0.5 * (np.asarray(state0.p) + np.asarray(state1.p)), qm)
        A0, A1 = self._A_at(imm0.s), self._A_at(imm1.s)
        F = -(A1 - A0) @ (0.5 * (v0 + v1)) / self.dt
        if self.lagrange:
            dA_mid = self.table_A.derivative(immm.s).reshape(self.n, self.n)
            F[0:6] += self._lagrange_term(v0, v1, A0, A1, imm1.s - imm0.s, dA_mid,
                                          immm.gradient)
        return F

    def _midpoint(self, state: State, wrench: np.ndarray, imm0: Immersion) -> State:
        """
        One implicit-midpoint step (module docstring), the iteration in floats where it can.

        Per iteration: the pose at the end and the midpoint (floats), their wetted fractions
        (:func:`.immersion.fraction_of_axis`), A_q(s₁) and the buoyancy data at s_m (one small
        product each), F, G and Λ, and one Cholesky solve of the symmetric positive definite
        B(s₁) + dt²/4 K + dt/2 C(s_m). A′(s_m) is evaluated only where Λ needs it (a turning
        point of s).
        """
        dt = self.dt
        hdt = 0.5 * dt
        wg = self.G_cmd @ wrench
        px0, py0, pz0 = (float(c) for c in state.p)
        qx, qy, qz, qw = (float(c) for c in state.q)
        v0 = np.concatenate([state.nu, state.eta_dot])
        s0 = imm0.s
        A0 = self._A_at(s0)
        Mq = self.Mq
        Mq6 = Mq[:6]
        h0, h1, h2, h3, h4, h5 = (0.5 * ((Mq6 + A0[:6]) @ v0)).tolist()      # ½ π₀
        # B(s₀) v₀ − dt K z₀ − dt²/4 K v₀ − dt/2 C₀ v₀
        base = (self._base_M + A0) @ v0 - self._base_K @ state.eta
        dCv0 = self._dC @ v0
        v1 = v0.copy()
        lagrange = self.lagrange
        frac = self._fraction
        it = 0
        for it in range(1, _MAX_ITER + 1):
            vm = 0.5 * (v0 + v1)
            u, v, w, wx, wy, wz = vm[:6].tolist()
            tx, ty, tz = dt * wx, dt * wy, dt * wz
            qm = _qmul_exp(qx, qy, qz, qw, 0.5 * tx, 0.5 * ty, 0.5 * tz)
            q1 = _qmul_exp(qx, qy, qz, qw, tx, ty, tz)
            R = _rot(*qm)
            pz1 = pz0 + dt * (R[6] * u + R[7] * v + R[8] * w)
            s1 = frac(pz1, *q1)[1]
            _, sm, xwm, grad, _ = frac(0.5 * (pz0 + pz1), *qm)
            A1 = self._A_at(s1)
            F, e6 = self._external_parts(qm, R[6:], sm, xwm, vm, wg)
            # Kirchhoff's terms G(v_m, π_m) on the rigid rows, π_m = ½ (π₀ + B(s₁) v₁)
            c0, c1, c2, c3, c4, c5 = ((Mq6 + A1[:6]) @ v1).tolist()
            a0, a1, a2 = h0 + 0.5 * c0, h1 + 0.5 * c1, h2 + 0.5 * c2
            b0, b1, b2 = h3 + 0.5 * c3, h4 + 0.5 * c4, h5 + 0.5 * c5
            e6[0] -= wy * a2 - wz * a1
            e6[1] -= wz * a0 - wx * a2
            e6[2] -= wx * a1 - wy * a0
            e6[3] -= (wy * b2 - wz * b1) + (v * a2 - w * a1)
            e6[4] -= (wz * b0 - wx * b2) + (w * a0 - u * a2)
            e6[5] -= (wx * b1 - wy * b0) + (u * a1 - v * a0)
            if lagrange:
                lam = self._lagrange_factor(v0, v1, A0, A1, s1 - s0, sm, grad, vm)
                if lam != 0.0:
                    for i in range(6):
                        e6[i] += lam * grad[i]
            F[0:6] += e6
            csm = hdt * sm
            Lm = self._lhs0 + A1 + csm * self._dC
            r = base - csm * dCv0 + dt * F - Lm @ v1
            if it == 1:
                # the step's iteration matrix: B(s₁) + dt²/4 K + dt/2 C − dt/2 ∂F/∂v, the
                # hull loads' Jacobian at the first iterate (Newton-like; the fixed point,
                # the discrete equations and their tolerance are those of the plain iteration)
                lu = self._factor(Lm, self.loads is not None and sm > 0.0, hdt)
            dv = _lu_solve(lu, r)
            v1 = v1 + dv
            dl, vl = dv.tolist(), v1.tolist()
            d = max(max(dl), -min(dl))
            if not math.isfinite(sum(dl)) or d <= _TOL * (1.0 + max(max(vl), -min(vl))):
                break
        self.last_iterations = it
        vm = 0.5 * (v0 + v1)
        u, v, w, wx, wy, wz = vm[:6].tolist()
        wx, wy, wz = dt * wx, dt * wy, dt * wz
        qm = _qmul_exp(qx, qy, qz, qw, 0.5 * wx, 0.5 * wy, 0.5 * wz)
        q1 = _qmul_exp(qx, qy, qz, qw, wx, wy, wz)
        R = _rot(*qm)
        p1 = np.array((px0 + dt * (R[0] * u + R[1] * v + R[2] * w),
                       py0 + dt * (R[3] * u + R[4] * v + R[5] * w),
                       pz0 + dt * (R[6] * u + R[7] * v + R[8] * w)))
        A1 = self._A_at(frac(float(p1[2]), *q1)[1])
        self.last_rate_work = -0.5 * float(v0 @ (A1 - A0) @ v1)
        return State(step=state.step + 1, p=p1, q=np.array(q1), nu=v1[:6].copy(),
                     eta=state.eta + dt * vm[6:], eta_dot=v1[6:].copy())

    def _factor(self, Lm: np.ndarray, hull: bool, hdt: float):
        """LU factors of ``Lm`` − dt/2 × the hull loads' Jacobian (``hull``), or of ``Lm``."""
        M = Lm - hdt * self._hull_jacobian() if hull else Lm
        lu, piv, info = lapack.dgetrf(M)
        if info != 0 and hull:
            lu, piv, _ = lapack.dgetrf(Lm)
        return lu, piv

    def _lagrange_factor(self, v0, v1, A0, A1, ds: float, sm: float, grad, vm) -> float:
        """Return λ of Λ = λ ∇s_m (:meth:`_lagrange_term`), grad and vm as in the step."""
        g0, g1, g2, g3, g4, g5 = grad
        u, v, w, p, q, r = vm[:6].tolist()
        rate = self.dt * (g0 * u + g1 * v + g2 * w + g3 * p + g4 * q + g5 * r)
        if abs(ds) > 1e-14 and abs(rate) >= 0.5 * abs(ds):
            return 0.5 * float(v0 @ (A1 - A0) @ v1) / rate
        if abs(ds) > 1e-14:
            return 0.5 * float(v0 @ ((A1 - A0) / ds) @ v1)
        if not 0.0 < sm < 1.0:              # A′ is 0 at a clamped s (PchipTable.derivative)
            return 0.0
        dA = self.table_A.derivative(sm).reshape(self.n, self.n)
        return 0.5 * float(v0 @ dA @ v1)

    # ------------------------------------------------------------------ outputs
    def output_rows(self, rows: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(generalized_force, tip_deflection) of packed state rows with wrenches ``W``."""
        k = self._ne
        gen = np.empty((rows.shape[0], k))
        tip = np.empty((rows.shape[0], 3))
        lay = row_layout(k)
        for i, (r, w) in enumerate(zip(rows, W)):
            o = self.outputs(lay.state(r, 0), w)
            gen[i], tip[i] = o.generalized_force, o.tip_deflection
        return gen, tip

    def outputs(self, state: State, wrench) -> Outputs:
        """Return the outputs of ``state`` (generalized force on the elastic coordinates)."""
        ok = np.all(np.isfinite(state.q)) and np.linalg.norm(state.q) > 0 and \
            np.all(np.isfinite(state.p))
        if not ok:
            return Outputs(p=state.p, q=state.q, nu=state.nu, eta=state.eta,
                           eta_dot=state.eta_dot, generalized_force=np.full(self._ne, math.nan),
                           tip_deflection=np.full(3, math.nan))
        return Outputs(p=state.p, q=state.q, nu=state.nu, eta=state.eta,
                       eta_dot=state.eta_dot,
                       generalized_force=self.generalized_force(state, wrench),
                       tip_deflection=self.tip_rows @ state.eta)


class ExitRunner(Runner):
    """:class:`..dynamics.runner.Runner` of an :class:`ExitStepper` (its outputs need the position)."""  # noqa: E501

    def _batch_outputs(self, rows: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.stepper.output_rows(rows, W)

    def snapshot(self) -> tuple:
        """
        Return the runner's snapshot and the stepper's twin of the last state.

        A step from a state on one end continues from that end's own coordinates when the
        state is the twin's (``ExitStepper._end_twin``): going back to a state therefore
        also needs the twin of that time, for the same bits.
        """
        st = self.stepper
        return (super().snapshot(), st._twin, st.last_path)

    def restore(self, snap: tuple) -> None:
        """Go back to a :meth:`snapshot`, the stepper's twin included."""
        base, twin, path = snap
        super().restore(base)
        self.stepper._twin, self.stepper.last_path = twin, path


def make_runner(stepper, **kw) -> Runner:
    """Return the runner of ``stepper``: :class:`ExitRunner` for an :class:`ExitStepper`."""
    return (ExitRunner if isinstance(stepper, ExitStepper) else Runner)(stepper, **kw)

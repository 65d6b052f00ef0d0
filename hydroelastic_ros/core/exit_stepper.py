"""
Water exit and entry: the coupled stepper in the family's fixed coordinates (doc/exit.md).

Coordinates. The family (:mod:`.family`) gives u = Φ z with Φ = [T, Φ_d] fixed for all s.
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
:mod:`.vehicle_loads` on the wetted load points only (strips weighted by their wetted length,
the hull-lift station and fins when below the waterline).

Schemes. (1) While the axis is entirely below the surface (s = 1) or entirely above it
(s = 0) over a step, s is constant and the step is today's :class:`.stepper.Stepper` (RKMK4
rigid body, exact ZOH modes) on the family's end fraction, in that fraction's wet modes Y
(all n_e of them on the retained coordinates, so the change of coordinates is exact):
η_w = YᵀB η, the frame moved by the rigid part of Y η (the wet mean axis). (2) Otherwise,
implicit midpoint in the fixed coordinates, the discrete momentum balance

    B(s₁) v₁ − B(s₀) v₀ = dt [F − G − K z_m − C v_m + Λ]_m,   z₁ = z₀ + dt v_m,

pose by the exponential map of the midpoint velocity. K and C enter linearly (one solve of
B(s₁) + dt²/4 K + dt/2 C per iteration): unconditionally stable for every elastic mode, and
an undamped mode keeps its amplitude (its frequency is low by (ωdt)²/12). The discrete energy
balance is exact for the stiffness and the Kirchhoff terms; the rate term gives exactly
ΔE = −½ v₀ᵀ ΔB v₁ per step under ``momentum``; under ``lagrange`` Λ = ½ v₀ᵀ(ΔB/Δs)v₁ ∇s_m
cancels it to O(dt³) per step (exactly for a translation). The nonlinear terms are converged
by fixed-point iteration to 1e-13 (contraction ~ |ω|dt and |A′| ṡ dt / |B|).

Damping: C(s) = (1 − s) C₀ + s C₁, C_e the modal damping 2ζω of the end fraction's modes
(C₀ = diag(2ζω_d) in the dry coordinates, C₁ = B₁Y₁ diag(2ζω₁) Y₁ᵀB₁), so each end path
applies exactly the damping of the midpoint scheme at that end.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import math

import numpy as np
import scipy.linalg as sla

from .beam import distributed_mass_matrix, interpolate, point_load_matrix
from .config import check_station, resolve_body_limits, RunConfig
from .dofs import rigid_shapes
from .immersion import Immersion, PchipTable, wetted_fraction
from .rigid import _qmul_exp
from .runner import Runner
from .state import Outputs, State
from .stepper import quaternion_from_rpy, rotation_matrix, select_modes, Stepper
from .vehicle_loads import VehicleLoads

FORCE_MODELS = ('lagrange', 'momentum')
#: The default force model (doc/exit.md §3 gives the reasons).
DEFAULT_FORCE_MODEL = 'lagrange'
_TOL = 1e-13
_MAX_ITER = 40


def _cross(a, b) -> list:
    """Return a × b of two 3-vectors as a list (np.cross costs ~10 µs a call)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return [a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0]


def _skew_terms(v: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """Kirchhoff's terms G(v, π) on the six rigid rows (zeros on the elastic ones)."""
    g = np.zeros_like(v)
    vl, pl = v[:6].tolist(), pi[:6].tolist()
    w, v1, p1, p2 = vl[3:6], vl[0:3], pl[0:3], pl[3:6]
    a, b, c = _cross(w, p1), _cross(w, p2), _cross(v1, p1)
    g[0:6] = a + [b[0] + c[0], b[1] + c[1], b[2] + c[2]]
    return g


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
    A single basis (duck-typed as :class:`~hydroelastic_ros.io.basis.Basis`) at an end fraction.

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
    family : hydroelastic_ros.io.family.Family (duck-typed: core does not import io)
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
        parts = [Aq.reshape(s.size, -1), buoy.reshape(s.size, -1),
                 np.asarray(f.displaced_mass_kg, dtype=float)[:, None],
                 np.asarray(f.centre_of_buoyancy_m, dtype=float), wet]
        self._sizes = [p.shape[1] for p in parts]
        self.table = PchipTable(s, np.hstack(parts))
        self.fractions = s
        self.weight_e = Pe.T @ (np.asarray(f.mass_matrix, dtype=float) @ T3)   # (n_e, 3)
        self.mass = float(f.mass_kg)
        self.r_g = np.asarray(f.centre_of_gravity_m, dtype=float)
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
            L = VehicleLoads(hydro, x, f.beam_model, f.props, Pe)
            m = L.m
            xp = np.concatenate([L.strip_x, [L.xh], [fn[0] for fn in L.fins]])
            ix = np.concatenate([np.arange(m), [3 * m], 3 * m + 3 + 3 * np.arange(L.n_fins)])
            iy = np.concatenate([m + np.arange(m), [3 * m + 1],
                                 3 * m + 4 + 3 * np.arange(L.n_fins)])
            iz = np.concatenate([2 * m + np.arange(m), [3 * m + 2],
                                 3 * m + 5 + 3 * np.arange(L.n_fins)])
            lens = np.concatenate([np.asarray(hydro.strip_length_m, dtype=float),
                                   np.zeros(1 + L.n_fins)])
            self.loads = L
            self._load_points = (xp, ix.astype(int), iy.astype(int), iz.astype(int), lens)
            # wetted share of a strip: (x_w − its tail end) / its length, clipped; the
            # hull-lift station and fins (no length) are wetted when below the waterline
            self._points = lens == 0
            self._strip_lo = xp - 0.5 * lens
            safe = np.where(self._points, 1.0, lens)
            self._strip_inv = np.where(self._points, 0.0, 1.0 / safe)
        self._fast = None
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
    def tables(self, s: float):
        """(A_q, dA_q/ds, buoyancy rows (n_e, 3), displaced mass, centre of buoyancy, wet Hz)."""
        val, der = self.table.eval(s)
        n, ne = self.n, self._ne
        a = self._sizes
        i0, i1, i2, i3 = a[0], a[0] + a[1], a[0] + a[1] + 1, a[0] + a[1] + 4
        return (val[:i0].reshape(n, n), der[:i0].reshape(n, n), val[i0:i1].reshape(ne, 3),
                float(val[i1]), val[i2:i3], val[i3:])

    def mass_matrix(self, s: float) -> np.ndarray:
        """B(s) = M_q + A_q(s) on the retained coordinates."""
        return self.Mq + self.tables(s)[0]

    def damping_matrix(self, s: float) -> np.ndarray:
        """C(s) = (1 − s) C₀ + s C₁ (module docstring)."""
        return (1.0 - s) * self.C0 + s * self.C1

    def immersion(self, p, q) -> Immersion:
        """Return the wetted fraction of the pose (p, q) (:func:`.immersion.wetted_fraction`)."""
        q = np.asarray(q, dtype=float)
        R = rotation_matrix(q / np.linalg.norm(q))
        return wetted_fraction(p, R, x_tail=self.x_tail, x_nose=self.x_nose,
                               z_surface=self.free_surface_z, r_max=self.r_max)

    def wet_frequencies(self, s: float) -> np.ndarray:
        """Return the family's wet frequencies (Hz, ``wet_names`` order) at ``s``, C¹ in s."""
        return self.tables(s)[5]

    # ------------------------------------------------------------------ loads
    def _hull_loads(self, q, v, x_w: float):
        """Hull loads of :mod:`.vehicle_loads` on the wetted load points: (τ (6), gen (n_e))."""
        L = self.loads
        xp, ix, iy, iz, lens = self._load_points
        vc = tuple(float(c) for c in self.config.current_velocity)
        f, _ = L.forces(q, v[:6].tolist(), L.elastic_velocity(v[6:]), vc)
        wt = np.clip((x_w - self._strip_lo) * self._strip_inv, 0.0, 1.0)
        wt[self._points] = xp[self._points] <= x_w
        f[ix] *= wt
        f[iy] *= wt
        f[iz] *= wt
        fx, fy, fz = f[ix].sum(), f[iy].sum(), f[iz].sum()
        za = L.za
        tau = np.array([fx, fy, fz, -za * fy, za * fx - float(xp @ f[iz]),
                        float(xp @ f[iy])])
        return tau, L.generalized_force(f)

    def _external(self, R, q, imm: Immersion, v, wrench_gen, tab):
        """F: command, weight, buoyancy, hull loads (all rows)."""
        _, _, buoy_e, m_disp, r_b, _ = tab
        F = wrench_gen.copy()
        g = self.config.gravity_mps2
        if g > 0:
            gb = R[2, :] * -g                        # Rᵀ (0, 0, −g)
            W = self.mass * gb
            F[0:3] += W
            F[3:6] += _cross(self.r_g.tolist(), W.tolist())
            Bf = -m_disp * gb
            F[0:3] += Bf
            F[3:6] += _cross(r_b.tolist(), Bf.tolist())
            F[6:] += self.weight_e @ gb - buoy_e @ gb
        if self.loads is not None and imm.s > 0.0:
            tau, gen = self._hull_loads(q, v, imm.x_waterline)
            F[0:6] += tau
            F[6:] += gen
        return F

    def generalized_force(self, state: State, wrench) -> np.ndarray:
        """External generalized force on the elastic coordinates at ``state`` (n_e,)."""
        q = np.asarray(state.q, dtype=float)
        q = q / np.linalg.norm(q)
        R = rotation_matrix(q)
        imm = self.immersion(state.p, q)
        v = np.concatenate([state.nu, state.eta_dot])
        F = self._external(R, q, imm, v, self.G_cmd @ np.asarray(wrench, dtype=float),
                           self.tables(imm.s))
        return F[6:]

    # ------------------------------------------------------------------ state
    def initial_state(self) -> State:
        """Return the configured pose and ``initial_velocity``, elastic coordinates static."""
        c = self.config
        q0 = quaternion_from_rpy(*np.radians(np.asarray(c.initial_rpy_deg, dtype=float)))
        p0 = np.array(c.initial_position, dtype=float)
        nu0 = self.initial_velocity.copy()
        imm = self.immersion(p0, q0)
        tab = self.tables(imm.s)
        B = self.Mq + tab[0]
        R = rotation_matrix(q0)
        v = np.concatenate([nu0, np.zeros(self._ne)])
        F = self._external(R, q0, imm, v, np.zeros(self.n), tab)
        # quasi-static: elastic accelerations zero, rigid ones from the rigid rows
        a = np.linalg.solve(B[:6, :6], F[:6])
        eta0 = np.linalg.solve(self.Kq[6:, 6:], F[6:] - B[6:, :6] @ a)
        return State(step=0, p=p0, q=q0, nu=nu0, eta=eta0, eta_dot=np.zeros(self._ne))

    def energy(self, state: State) -> dict:
        """Body kinetic ½vᵀM_qv, fluid kinetic ½vᵀA_qv, strain ½ηᵀKη, gravity m g z (J)."""
        s = self.immersion(state.p, state.q).s
        A = self.tables(s)[0]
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

    def _margin_steps(self, state: State, imm: Immersion, j: int) -> int:
        """Return how many steps the body surely stays on end j (a vertical speed bound)."""
        c = abs(float(rotation_matrix(state.q / np.linalg.norm(state.q))[2, 0]))
        depth = (imm.s_raw - 1.0 if j == 1 else -imm.s_raw) * max(c * self.length, 0.0)
        if not math.isfinite(depth):
            depth = 1e9
        vmax = float(np.linalg.norm(state.nu[:3]) + np.linalg.norm(state.nu[3:]) *
                     max(abs(self.x_tail), abs(self.x_nose)))
        amax = 6.0 * 9.80665 + 4.0 * self.config.max_force_n / self.mass
        dt = self.dt
        k = 0
        while k < 1_000_000:
            t = (k + 1) * dt
            if 2.0 * vmax * t + amax * t * t >= depth:
                break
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
                k = min(self._margin_steps(state, imm, j), n)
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
        t0, t1, tm = self.tables(imm0.s), self.tables(imm1.s), self.tables(immm.s)
        F = -(t1[0] - t0[0]) @ (0.5 * (v0 + v1)) / self.dt
        if self.lagrange:
            F[0:6] += self._lagrange_term(v0, v1, t0[0], t1[0], imm1.s - imm0.s, tm[1],
                                          immm.gradient)
        return F

    def _midpoint(self, state: State, wrench: np.ndarray, imm0: Immersion) -> State:
        dt = self.dt
        wg = self.G_cmd @ wrench
        p0, q0 = np.asarray(state.p, dtype=float), np.asarray(state.q, dtype=float)
        v0 = np.concatenate([state.nu, state.eta_dot])
        z0 = np.concatenate([np.zeros(6), state.eta])
        tab0 = self.tables(imm0.s)
        A0 = tab0[0]
        pi0 = (self.Mq + A0) @ v0
        K = self.Kq
        base = pi0 - dt * (K @ z0) - (0.25 * dt * dt) * (K @ v0)
        lhs_fixed = self.Mq + (0.25 * dt * dt) * K
        v1 = v0.copy()
        qx, qy, qz, qw = q0.tolist()
        it = 0
        for it in range(1, _MAX_ITER + 1):
            vm = 0.5 * (v0 + v1)
            wx, wy, wz = (dt * vm[3:6]).tolist()
            qm = np.array(_qmul_exp(qx, qy, qz, qw, 0.5 * wx, 0.5 * wy, 0.5 * wz))
            q1 = np.array(_qmul_exp(qx, qy, qz, qw, wx, wy, wz))
            Rm = rotation_matrix(qm)
            p1 = p0 + dt * (Rm @ vm[0:3])
            imm1 = self.immersion(p1, q1)
            immm = self.immersion(0.5 * (p0 + p1), qm)
            tab1 = self.tables(imm1.s)
            tabm = self.tables(immm.s)
            A1 = tab1[0]
            C = self.damping_matrix(immm.s)
            F = self._external(Rm, qm, immm, vm, wg, tabm)
            F = F - _skew_terms(vm, 0.5 * (pi0 + (self.Mq + A1) @ v1))
            if self.lagrange:
                F[0:6] += self._lagrange_term(v0, v1, A0, A1, imm1.s - imm0.s, tabm[1],
                                              immm.gradient)
            v_new = np.linalg.solve(lhs_fixed + A1 + (0.5 * dt) * C,
                                    base - (0.5 * dt) * (C @ v0) + dt * F)
            done = np.max(np.abs(v_new - v1)) <= _TOL * (1.0 + np.max(np.abs(v_new)))
            v1 = v_new
            if done or not np.all(np.isfinite(v1)):
                break
        self.last_iterations = it
        vm = 0.5 * (v0 + v1)
        wx, wy, wz = (dt * vm[3:6]).tolist()
        qm = np.array(_qmul_exp(qx, qy, qz, qw, 0.5 * wx, 0.5 * wy, 0.5 * wz))
        q1 = np.array(_qmul_exp(qx, qy, qz, qw, wx, wy, wz))
        p1 = p0 + dt * (rotation_matrix(qm) @ vm[0:3])
        A1 = self.tables(self.immersion(p1, q1).s)[0]
        self.last_rate_work = -0.5 * float(v0 @ (A1 - A0) @ v1)
        return State(step=state.step + 1, p=p1, q=q1, nu=v1[:6].copy(),
                     eta=state.eta + dt * vm[6:], eta_dot=v1[6:].copy())

    # ------------------------------------------------------------------ outputs
    def output_rows(self, rows: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(generalized_force, tip_deflection) of packed state rows with wrenches ``W``."""
        k = self._ne
        gen = np.empty((rows.shape[0], k))
        tip = np.empty((rows.shape[0], 3))
        for i, (r, w) in enumerate(zip(rows, W)):
            st = State(step=0, p=r[0:3], q=r[3:7], nu=r[7:13], eta=r[13:13 + k],
                       eta_dot=r[13 + k:])
            o = self.outputs(st, w)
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
    """:class:`.runner.Runner` of an :class:`ExitStepper` (its outputs need the position)."""

    def _batch_outputs(self, rows: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.stepper.output_rows(rows, W)


def make_runner(stepper, **kw) -> Runner:
    """Return the runner of ``stepper``: :class:`ExitRunner` for an :class:`ExitStepper`."""
    return (ExitRunner if isinstance(stepper, ExitStepper) else Runner)(stepper, **kw)

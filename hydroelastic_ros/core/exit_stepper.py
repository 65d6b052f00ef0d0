"""
Water exit and entry: the coupled stepper in the family's fixed coordinates (doc/exit.md).

Coordinates. The family (:mod:`.family`) gives u = Φ z with Φ = [T, Φ_d] fixed for all s.
The run keeps the six rigid coordinates as the large motion of the body frame ``base_link``
(pose p, q; body velocity ν, integrated on the group) and the retained dry elastic coordinates
η (``max_modes`` / ``max_mode_frequency_hz`` applied to the dry frequencies). With
v = [ν, η̇] the kinetic energy of body and fluid is ½ vᵀ B(s) v, B = M_q + A_q(s), including
the rigid–elastic coupling blocks of A_q (the dry modes are M- but not A-orthogonal to the
rigid shapes, so the frame is the structural mean axis, not the wet one).

Equations, with π = B(s) v the generalized momentum and s = s(p, q) (:mod:`.immersion`):

    π̇ + G(v, π) + K_q z + C v = F(p, q, v) + Λ,
    G = [ω × π₁; ω × π₂ + v₁ × π₁; 0]       (Kirchhoff's terms: vᵀG = 0)

``momentum`` (von Kármán): Λ = 0, so dE/dt = vᵀF − ½ vᵀ Ȧ v (E = ½vᵀBv + ½zᵀKz);
``lagrange``: Λ = ½ (vᵀ A′(s) v) ∇s, ∇s the body-frame gradient of s (ṡ = ∇s·ν), so
dE/dt = vᵀF. F holds the command (consistent nodal loads at the thrust point), weight,
buoyancy of the wetted volume (rigid rows from the displaced mass and centre of buoyancy at s;
elastic rows from the wetted line density), and the viscous strip loads of the hull on the
wetted strips only (axial drag scaled by s, cross-flow drag per strip weighted by its wetted
length).

Scheme: implicit midpoint in the fixed coordinates, the discrete momentum balance

    B(s₁) v₁ − B(s₀) v₀ = dt [F − G − K z_m − C v_m + Λ]_m,   z₁ = z₀ + dt v_m,

pose by the exponential map of the midpoint velocity. K and C enter linearly (one solve of
B(s₁) + dt²/4 K + dt/2 C per iteration): unconditionally stable for every elastic mode,
undamped modes keep their amplitude (frequency error (ωdt)²/12). The discrete energy
balance is exact for the stiffness and the Kirchhoff terms; the rate term gives exactly
ΔE = −½ v₀ᵀ ΔB v₁ per step under ``momentum``, and under ``lagrange`` Λ = ½ v₀ᵀ(ΔB/Δs)v₁ ∇s_m
cancels it to O(dt³) per step (exactly for a translation). The nonlinear terms are
converged by fixed-point iteration (contraction ~ |ω|dt and |A′| ṡ dt / |B|) to 1e-13.
"""
from __future__ import annotations

import math

import numpy as np

from .beam import distributed_mass_matrix, interpolate, point_load_matrix
from .config import check_station, resolve_body_limits, RunConfig
from .dofs import rigid_shapes
from .immersion import Immersion, PchipTable, wetted_fraction
from .rigid import _qmul_exp
from .state import Outputs, State
from .stepper import quaternion_from_rpy, rotation_matrix, select_modes

FORCE_MODELS = ('lagrange', 'momentum')
#: The default force model (doc/exit.md §3 gives the reasons).
DEFAULT_FORCE_MODEL = 'lagrange'
_TOL = 1e-13
_MAX_ITER = 40


def _cross(a, b) -> list:
    """a × b of two 3-vectors, as a list (np.cross costs ~10 µs a call)."""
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


class ExitStepper:
    """
    Stepper of a body crossing the free surface, on a basis family (module docstring).

    Parameters
    ----------
    family : hydroelastic_ros.io.family.Family (duck-typed: core does not import io)
    config : RunConfig
    force_model : 'lagrange' or 'momentum'
    free_surface_z : float
        World height of the free surface (m).
    initial_velocity : sequence of 6 floats
        Body-frame velocity at step 0 (m/s, rad/s).
    viscous : bool
        Apply the family's hull strip loads (False: potential flow only, for the energy checks).

    """

    def __init__(self, family, config: RunConfig, *, force_model: str = DEFAULT_FORCE_MODEL,
                 free_surface_z: float = 0.0, initial_velocity=(0.0,) * 6,
                 viscous: bool = True):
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
        self.dt = self.config.dt
        x = np.asarray(f.nodes_x, dtype=float)
        self.station_x = x
        self.x_tail, self.x_nose = float(f.x_tail_m), float(f.x_nose_m)
        self.length = self.x_nose - self.x_tail
        dry = np.asarray(f.dry_freq_hz, dtype=float)
        keep = select_modes(dry, max_modes=config.max_modes,
                            max_frequency_hz=config.max_mode_frequency_hz)
        cols = np.concatenate([np.arange(6), 6 + keep]).astype(int)
        self.mode_index = keep
        self.mode_names = tuple(str(n) for n in np.asarray(f.coordinate_names)[6 + keep])
        self.cols = cols
        n = cols.size
        self.n = n
        Phi = np.asarray(f.coordinate_shapes, dtype=float)[:, cols]
        self.Phi = Phi
        self.Mq = np.asarray(f.mass_q, dtype=float)[np.ix_(cols, cols)]
        Kq = np.asarray(f.stiffness_q, dtype=float)[np.ix_(cols, cols)]
        Kq[:6, :] = 0.0
        Kq[:, :6] = 0.0
        self.Kq = Kq
        omega_d = 2 * np.pi * dry[keep]
        self.omega_dry = omega_d
        if config.modal_damping_ratios:
            if len(config.modal_damping_ratios) != keep.size:
                raise ValueError(f'modal_damping_ratios: expected {keep.size} values (retained '
                                 f'coordinates), got {len(config.modal_damping_ratios)}')
            zeta = np.array(config.modal_damping_ratios, dtype=float)
        else:
            zeta = np.full(keep.size, config.modal_damping_ratio)
        self.zeta = zeta
        C = np.zeros((n, n))
        C[6:, 6:] = np.diag(2 * zeta * omega_d)
        self.C = C
        # per-fraction tables: A_q (n, n), buoyancy on the elastic rows per unit g_b (n_e, 3),
        # displaced mass, centre of buoyancy (3), wet frequencies (k)
        Aq = np.asarray(f.added_mass_q, dtype=float)[:, cols][:, :, cols]
        T3 = rigid_shapes(x, 0.0)[:, :3]
        ld = np.asarray(f.displaced_line_density, dtype=float)
        Pe = Phi[:, 6:]
        buoy = np.stack([Pe.T @ (distributed_mass_matrix(x, ld[i], f.beam_model, f.props) @ T3)
                         for i in range(s.size)])
        self._ne = n - 6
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
        # command: consistent nodal loads at the thrust point, all rows
        self.thrust_x = check_station('thrust_point_x', self.x_tail if config.thrust_point_x
                                      is None else config.thrust_point_x, x)
        P = point_load_matrix(x, self.thrust_x, f.beam_model, f.props)
        self.G_cmd = Phi.T @ P                                                  # (n, 6)
        self.tip_x = None
        self.set_tip_station(self.x_nose if config.tip_station_x is None
                             else config.tip_station_x)
        self._strips = None
        hydro = getattr(f, 'hydrodynamics', None)
        if viscous and hydro is not None:
            xs = np.asarray(hydro.strip_x_m, dtype=float)
            it = interpolate(x, xs, f.beam_model, f.props)
            rows = np.stack([it['u'] @ Phi, it['v'] @ Phi, it['w'] @ Phi], axis=1)   # (m,3,n)
            lens = np.asarray(hydro.strip_length_m, dtype=float)
            cdc = 0.5 * hydro.density_kg_m3 * np.asarray(hydro.strip_cdc) * \
                np.asarray(hydro.strip_diameter_m) * lens
            self._strips = (xs, lens, rows, cdc,
                            0.5 * hydro.density_kg_m3 * hydro.axial_cd * hydro.axial_area_m2)
        self.n_modes = self._ne
        self._fast = None
        self.last_rate_work = 0.0       # −½ v₀ᵀ ΔB v₁ of the last step (J)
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

    def immersion(self, p, q) -> Immersion:
        """The wetted fraction of the pose (p, q) (:func:`.immersion.wetted_fraction`)."""
        R = rotation_matrix(np.asarray(q, dtype=float) / np.linalg.norm(q))
        return wetted_fraction(p, R, x_tail=self.x_tail, x_nose=self.x_nose,
                               z_surface=self.free_surface_z, r_max=self.r_max)

    def wet_frequencies(self, s: float) -> np.ndarray:
        """The family's wet frequencies (Hz, ``wet_names`` order) at ``s``, C¹ in s."""
        return self.tables(s)[5]

    # ------------------------------------------------------------------ loads
    def _external(self, R, imm: Immersion, v, wrench_gen, tab):
        """F: command, weight, buoyancy, viscous strips (all rows)."""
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
        if self._strips is not None and imm.s > 0.0:
            xs, lens, rows, cdc, ax = self._strips
            vc = R.T @ np.asarray(self.config.current_velocity, dtype=float)
            wet = np.clip((imm.x_waterline - (xs - 0.5 * lens)) / lens, 0.0, 1.0)
            vel = rows @ v - vc                           # (m, 3) section velocity rel. water
            vn = vel[:, 1:3]
            sp = np.sqrt(vn[:, 0] ** 2 + vn[:, 1] ** 2)
            fn = np.zeros_like(vel)
            fn[:, 1:3] = -(wet * cdc * sp)[:, None] * vn
            F += np.einsum('mkn,mk->n', rows, fn)
            u = float(v[0] - vc[0])
            F[0] += -imm.s * ax * abs(u) * u
        return F

    def generalized_force(self, state: State, wrench) -> np.ndarray:
        """External generalized force on the elastic coordinates at ``state`` (n_e,)."""
        q = np.asarray(state.q, dtype=float)
        R = rotation_matrix(q / np.linalg.norm(q))
        imm = self.immersion(state.p, q)
        v = np.concatenate([state.nu, state.eta_dot])
        F = self._external(R, imm, v, self.G_cmd @ np.asarray(wrench, dtype=float),
                           self.tables(imm.s))
        return F[6:]

    # ------------------------------------------------------------------ state
    def initial_state(self) -> State:
        """Configured pose and ``initial_velocity``; elastic coordinates quasi-static."""
        c = self.config
        q0 = quaternion_from_rpy(*np.radians(np.asarray(c.initial_rpy_deg, dtype=float)))
        p0 = np.array(c.initial_position, dtype=float)
        nu0 = self.initial_velocity.copy()
        imm = self.immersion(p0, q0)
        tab = self.tables(imm.s)
        B = self.Mq + tab[0]
        R = rotation_matrix(q0)
        v = np.concatenate([nu0, np.zeros(self._ne)])
        F = self._external(R, imm, v, np.zeros(self.n), tab)
        # quasi-static: elastic accelerations zero, rigid ones from the rigid rows
        a = np.linalg.solve(B[:6, :6], F[:6])
        eta0 = np.linalg.solve(self.Kq[6:, 6:], F[6:] - B[6:, :6] @ a) if self._ne else \
            np.zeros(0)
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

    def step(self, state: State, wrench) -> State:
        """Advance one step of ``dt`` with ``wrench`` held (module docstring: the scheme)."""
        dt = self.dt
        n = self.n
        wg = self.G_cmd @ np.asarray(wrench, dtype=float)
        p0, q0 = np.asarray(state.p, dtype=float), np.asarray(state.q, dtype=float)
        v0 = np.concatenate([state.nu, state.eta_dot])
        z0 = np.concatenate([np.zeros(6), state.eta])
        imm0 = self.immersion(p0, q0)
        tab0 = self.tables(imm0.s)
        A0 = tab0[0]
        pi0 = (self.Mq + A0) @ v0
        K, C = self.Kq, self.C
        base = pi0 - dt * (K @ z0) - (0.25 * dt * dt) * (K @ v0) - (0.5 * dt) * (C @ v0)
        lhs_fixed = self.Mq + (0.25 * dt * dt) * K + (0.5 * dt) * C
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
            B1 = self.Mq + A1
            F = self._external(Rm, immm, vm, wg, tabm)
            F = F - _skew_terms(vm, 0.5 * (pi0 + B1 @ v1))
            if self.lagrange:
                ds = imm1.s - imm0.s
                dA = (A1 - A0) / ds if abs(ds) > 1e-14 else tabm[1]
                F[0:6] += (0.5 * float(v0 @ dA @ v1)) * immm.gradient
            v_new = np.linalg.solve(lhs_fixed + A1, base + dt * F)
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
        eta1 = state.eta + dt * vm[6:]
        del n
        return State(step=state.step + 1, p=p1, q=q1, nu=v1[:6].copy(), eta=eta1,
                     eta_dot=v1[6:].copy())

    def advance(self, state: State, wrench, n: int) -> State:
        """``n`` steps with the same held ``wrench``."""
        for _ in range(int(n)):
            state = self.step(state, wrench)
        return state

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
        if not (np.all(np.isfinite(state.q)) and np.linalg.norm(state.q) > 0):
            nan = np.full(self._ne, math.nan)
            return Outputs(p=state.p, q=state.q, nu=state.nu, eta=state.eta,
                           eta_dot=state.eta_dot, generalized_force=nan,
                           tip_deflection=np.full(3, math.nan))
        gen = self.generalized_force(state, wrench)
        return Outputs(p=state.p, q=state.q, nu=state.nu, eta=state.eta,
                       eta_dot=state.eta_dot, generalized_force=gen,
                       tip_deflection=self.tip_rows @ state.eta)

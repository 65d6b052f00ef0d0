"""
Station loads and sensor sections of a body crossing the free surface (doc/exit.md §6).

The structural outputs of :mod:`..loads.structural` for an :class:`.exit_stepper.ExitStepper`: the
same stations, topics and conventions, computed in the family's fixed coordinates
u = Φ z, z = [rigid six, retained dry coordinates], at the wetted fraction s of the pose.

Internal loads, by the mode-acceleration method. Cut the body at x_s; the forward part is
in equilibrium under the external loads on it, its inertial loads and the load R the aft
part exerts on it across the cut:

    R = −Σ_fwd f_ext + Σ_fwd f_inertia          (force and moment about (x_s, 0, 0))

* f_ext: the command (a point load at the thrust point), the weight (M T g_b, nodal), the
  buoyancy of the wetted part (−M_ρ(s) T g_b, M_ρ the consistent mass matrix of the wetted
  line density ρπr² at s), the hull loads on the wetted load points (each a point load at
  its strip or station, weighted by its wetted length as in the stepper) and, under
  ``lagrange``, Λ = ½ vᵀA′(s)v ∇s, which is exactly a point force at the waterline station
  (its moment is (x_w, 0, 0) × its force; doc/exit.md §6).
* f_inertia: the generalized accelerations v̇ of the stepper's own equations at the state,

      B(s) v̇ = F − G − K z − C(s) v − A′(s) ṡ v + Λ,

  distributed over the nodes as M Φ v̇ (structure, exact) plus the fluid's
  P A(s) v̇ + P A′(s) ṡ v (momentum rate of the added mass) plus the Kirchhoff terms G
  distributed as the rigid-acceleration field of B(s) (as the single basis does with its
  velocity-dependent rigid inertia: the cut at the tail sees nothing). P = M Φ_f M_f⁻¹ maps a
  generalized force on *all* the family's coordinates Φ_f (30 per kind by default) to nodal
  forces; A_f(s) (all coordinates × retained ones) is the family's added mass, interpolated
  as the stepper's (PCHIP, entry by entry).

Approximation: the family stores A(s) projected on its coordinates, not the FE added mass;
P A_f(s) Φ_f-column is the added-mass force field of the coordinates' span (the mass-weighted
shapes), its resultants exact, its distribution along x that of ~30 shapes per kind (at s = 1
against Case A's BEM field: doc/exit.md §6). The Lagrange term's elastic components (the
waterline point moving with the bending) are not in the stepper (Λ acts on its rigid rows);
here it is the point force it is. Sensor sections and the deflected axis are the retained
coordinates' displacement Φ_e η in the structural mean-axis frame, without a static
correction of the truncated coordinates (as the family run's tip deflection).

Rows are evaluated one at a time by the same function, live and in a replay window, so the
numbers are the same bits either way.
"""
from __future__ import annotations

import numpy as np

from .exit_stepper import _rot, _unit
from .immersion import PchipTable
from ..dynamics.blas import built_with_one_blas_thread
from ..loads.structural import (_heaviside, _resultant_rows, _wrench_transport, cut_operator,
                                outer_fibre_stress, rotation_vector_quaternion, section_rows,
                                stress_factors, StructuralOutputs)
from ..modal.beam import distributed_mass_matrix
from ..modal.dofs import rigid_shapes

__all__ = ['FamilyStructuralModel', 'FamilyStructuralOutputs']


def _kirchhoff(v, pi) -> np.ndarray:
    """G(v, π) on the rigid rows (6): [ω × π₁; ω × π₂ + v₁ × π₁]."""
    u, vv, w, p, q, r = v[:6].tolist()
    a0, a1, a2, b0, b1, b2 = pi[:6].tolist()
    return np.array([q * a2 - r * a1, r * a0 - p * a2, p * a1 - q * a0,
                     (q * b2 - r * b1) + (vv * a2 - w * a1),
                     (r * b0 - p * b2) + (w * a0 - u * a2),
                     (p * b1 - q * b0) + (u * a1 - vv * a0)])


class FamilyStructuralModel:
    """
    Station-load and sensor-section tables of one :class:`.exit_stepper.ExitStepper`.

    The interface of :class:`..loads.structural.StructuralModel` (``evaluate``, ``sensor_poses``,
    ``load_stations``, ``sensor_stations``, ``stress_factor``), with the position ``p`` of
    every row (the wetted fraction depends on it).
    """

    @built_with_one_blas_thread
    def __init__(self, stepper, load_stations=(), sensor_stations=(), *,
                 section_radius_m=None, youngs_modulus_pa=None,
                 load_components=(0, 1, 2, 3, 4, 5), sensor_components=(0, 1, 2, 3, 4, 5)
                 ) -> None:
        ex = stepper
        f = ex.family
        self.stepper = ex
        x = np.asarray(f.nodes_x, dtype=float)
        self.nodes_x = x
        self.load_stations = tuple(load_stations)
        self.sensor_stations = tuple(sensor_stations)
        self.load_components = tuple(load_components)
        self.sensor_components = tuple(sensor_components)
        comp = list(load_components)
        cols = ex.cols
        M = np.asarray(f.mass_matrix, dtype=float)
        Phi_f = np.asarray(f.coordinate_shapes, dtype=float)
        Mq_f = np.asarray(f.mass_q, dtype=float)
        fr = np.asarray(f.wetted_fraction, dtype=float)
        T3 = rigid_shapes(x, 0.0)[:, :3]
        Pt = np.linalg.solve(Mq_f, (M @ Phi_f).T).T          # M Φ_f M_f⁻¹ (6n, n_f)
        self._Mq_cols = Mq_f[:, cols]                          # (n_f, n)
        Aq = np.asarray(f.added_mass_q, dtype=float)[:, :, cols]
        self._n_f = Mq_f.shape[0]
        self._table_A = PchipTable(fr, Aq.reshape(fr.size, -1))
        ld = np.asarray(f.displaced_line_density, dtype=float)
        Mrho = [distributed_mass_matrix(x, ld[i], f.beam_model, f.props) for i in range(fr.size)]
        ends = (float(x[0]), float(x[-1]))
        rt = np.array([ex.thrust_x, 0.0, 0.0])
        L = ex.loads
        if L is not None:
            m = L.m
            px = np.concatenate([L.strip_x] * 3 + [np.full(3, L.xh)]
                                + [np.full(3, fn[0]) for fn in L.fins])
            dirs = np.vstack([np.tile([1.0, 0.0, 0.0], (m, 1)), np.tile([0.0, 1.0, 0.0], (m, 1)),
                              np.tile([0.0, 0.0, 1.0], (m, 1))] + [np.eye(3)] * (1 + L.n_fins))
        Q, Cw, Wg, Bu, Gh, xs = [], [], [], [], [], []
        for st in self.load_stations:
            S = cut_operator(x, st.x)
            Q.append((S @ Pt)[comp])
            Ets = _wrench_transport(rt - np.array([st.x, 0.0, 0.0]))
            Cw.append((_heaviside(np.array([ex.thrust_x]), st.x, ends)[0] * Ets)[comp])
            Wg.append((S @ M @ T3)[comp])
            Bu.append(S[comp])
            if L is not None:
                Gh.append((_resultant_rows(px, L.za, dirs, st.x)
                           * _heaviside(px, st.x, ends)[None, :])[comp])
            xs.append(st.x)
        nl = len(self.load_stations)
        nc = len(comp)
        self._nl, self._nc = nl, nc
        if nl:
            self._Q = np.ascontiguousarray(np.vstack(Q))
            self._Cw = np.vstack(Cw)
            self._Wg = np.vstack(Wg)
            # the nodal buoyancy per unit g_b, M_ρ(s) T (6n, 3), interpolated node by node
            # (PCHIP is not linear: the cuts and the whole body's resultant are then taken
            # of the same interpolated field, so they agree)
            self._S = np.ascontiguousarray(np.vstack(Bu))
            self._Tt = np.ascontiguousarray(rigid_shapes(x, 0.0).T)
            self._table_B = PchipTable(fr, np.stack([Mr @ T3 for Mr in Mrho]).reshape(fr.size, -1))
            self._Gh = np.vstack(Gh) if L is not None else None
        self._station_x = np.array(xs, dtype=float)
        self._at_tail = self._station_x <= ends[0]
        self._at_nose = self._station_x >= ends[1]
        self._memo = [None, None, None]     # the last row's accelerations (shared, see below)
        # Λ as a point force at the waterline: [f; (x_w − x_s, 0, 0) × f] on the chosen rows
        self._comp = comp
        # ------------------------------------------------------------ stress
        self.stress_factor = None
        if nl and self.load_components == (0, 1, 2, 3, 4, 5):
            self.stress_factor = stress_factors(x, self.load_stations, f.props,
                                                section_radius_m, youngs_modulus_pa)
        # ------------------------------------------------------------ sensor sections
        rows = []
        if self.sensor_stations:
            Pe = ex.Phi[:, 6:]
            rows = [N @ Pe for N in section_rows(x, self.sensor_stations, f.beam_model,
                                                 f.props, sensor_components)]
        self.sensor_matrix = (np.ascontiguousarray(np.vstack(rows)) if rows
                              else np.zeros((0, ex.n_modes)))
        self.sensor_x = np.array([s.x for s in self.sensor_stations], dtype=float)

    # ------------------------------------------------------------------ evaluation
    def accelerations(self, p, q, nu, eta, eta_dot, wrench) -> dict:
        """
        v̇ of the stepper's equations at one state, and what the loads are made of.

        Returns a dict: ``vdot`` (n), ``s``, ``x_w``, ``sdot``, ``lam`` (Λ = lam ∇s),
        ``grad`` (∇s), ``G`` (Kirchhoff, 6), ``A``, ``dA`` (retained), ``g_b`` (3),
        ``hull`` (load-point forces or None), ``v``.
        """
        key = tuple(np.asarray(a, dtype=float).tobytes()
                    for a in (p, q, nu, eta, eta_dot, wrench))
        memo = self._memo
        ex = self.stepper
        if memo[0] is ex.config and memo[1] == key:        # a config change is a new object
            return memo[2]
        imm = ex.immersion(p, q)
        s, x_w = imm.s, imm.x_waterline
        qf = _unit(q)
        R = _rot(*qf)
        v = np.concatenate([np.asarray(nu, dtype=float), np.asarray(eta_dot, dtype=float)])
        eta = np.asarray(eta, dtype=float)
        wg = ex.G_cmd @ np.asarray(wrench, dtype=float)
        hull = None
        if ex.loads is not None and s > 0.0:
            F_hull, hull = ex.hull_loads(qf, v, x_w)
            F = wg + F_hull
        else:
            F = wg.copy()
        g = ex.config.gravity_mps2
        gb = np.zeros(3)
        if g > 0:
            gb = np.array(R[6:]) * -g                     # Rᵀ (0, 0, −g)
            F = F.copy()
            grav_e, grav_r = ex._gravity_parts(R[6:], s)
            F[6:] += grav_e
            F[0:6] += grav_r
        A = ex._A_at(s)
        dA = ex.table_A.derivative(s).reshape(ex.n, ex.n)
        B = ex.Mq + A
        grad = imm.gradient
        sdot = float(grad @ v[:6])
        G = _kirchhoff(v, B @ v)
        lam = 0.5 * float(v @ dA @ v) if ex.lagrange else 0.0
        rhs = F - ex.damping_matrix(s) @ v - sdot * (dA @ v)
        rhs[6:] -= ex.Kq[6:, 6:] @ eta
        rhs[0:6] += lam * grad - G
        vdot = np.linalg.solve(B, rhs)
        out = {'vdot': vdot, 's': s, 'x_w': x_w, 'sdot': sdot, 'lam': lam, 'grad': grad,
               'G': G, 'B': B, 'g_b': gb, 'g': g, 'hull': hull, 'v': v}
        memo[:] = [ex.config, key, out]
        return out

    def _loads_row(self, p, q, nu, eta, eta_dot, w) -> np.ndarray:
        """(nl·nc,) the station loads of one row (module docstring)."""
        a = self.accelerations(p, q, nu, eta, eta_dot, w)
        s, v, vdot = a['s'], a['v'], a['vdot']
        Af = self._table_A.value(s).reshape(self._n_f, -1)
        dAf = self._table_A.derivative(s).reshape(self._n_f, -1)
        Bf = self._Mq_cols + Af
        B = a['B']
        # structure and fluid: B_f v̇ + A_f′ ṡ v, and G as the rigid-acceleration field of B
        inertia = (Bf @ vdot + a['sdot'] * (dAf @ v)
                   + Bf[:, :6] @ np.linalg.solve(B[:6, :6], a['G']))
        gb = a['g_b']
        ext = self._Cw @ np.asarray(w, dtype=float)
        ext += self._Wg @ gb
        # a wrench at the waterline station (x_w, 0, 0), about it: Λ and the buoyancy correction
        x_w = a['x_w']
        Fw = [0.0, 0.0, 0.0]
        Mw = [0.0, 0.0, 0.0]
        if a['g'] > 0:
            nb = self._table_B.value(s).reshape(-1, 3) @ gb     # nodal M_ρ(s) T g_b
            ext -= self._S @ nb
            # the stepper's buoyancy resultant minus that of the nodal line density (≤ 0.6 %
            # of the displaced weight between stored fractions: the element the waterline
            # cuts), as a force and couple at the waterline station
            ex = self.stepper
            b = ex._b_at(s)
            ne = ex.n_modes
            m_disp = float(b[3 * ne])
            rx, ry, rz = b[3 * ne + 1:].tolist()
            bx, by, bz = (-m_disp * gb).tolist()
            tn = (self._Tt @ nb).tolist()
            Fw = [bx + tn[0], by + tn[1], bz + tn[2]]
            Mw = [(ry * bz - rz * by) + tn[3],
                  (rz * bx - rx * bz) + tn[4] + x_w * Fw[2],
                  (rx * by - ry * bx) + tn[5] - x_w * Fw[1]]
        if a['hull'] is not None:
            ext += self._Gh @ a['hull']
        lam = a['lam']
        if lam != 0.0:                               # Λ: a point force at (x_w, 0, 0)
            g0, g1, g2 = a['grad'][0:3].tolist()
            Fw = [Fw[0] + lam * g0, Fw[1] + lam * g1, Fw[2] + lam * g2]
        if any(Fw) or any(Mw):
            self._add_at_waterline(ext, Fw, Mw, x_w)
        return self._Q @ inertia - ext

    def _add_at_waterline(self, ext, F, M, x_w: float) -> None:
        """
        Add to ``ext`` the forward share of the wrench [F, M] at (x_w, 0, 0), M about it.

        The cut takes it whole forward of x_w, half on it, none aft (the point-load rule).
        """
        d = x_w - self._station_x
        fwd = (d > 0).astype(float)
        fwd[np.abs(d) <= 1e-12] = 0.5
        fwd[self._at_tail] = 1.0
        fwd[self._at_nose] = 0.0
        six = np.empty((d.size, 6))
        six[:, 0:3] = F
        six[:, 3] = M[0]
        six[:, 4] = M[1] - d * F[2]
        six[:, 5] = M[2] + d * F[1]
        ext += (six * fwd[:, None])[:, self._comp].reshape(-1)

    def evaluate(self, p, q, nu, eta, eta_dot, wrench, *, gravity_mps2: float = 0.0,
                 current=(0.0, 0.0, 0.0)) -> dict[str, np.ndarray]:
        """
        Station loads and sensor sections of m states (rows), as :meth:`.StructuralModel.evaluate`.

        ``gravity_mps2`` and ``current`` are the stepper's (given for the same signature).
        """
        q = np.asarray(q, dtype=float).reshape(-1, 4)
        m = q.shape[0]
        p = np.asarray(p, dtype=float).reshape(m, 3)
        k = self.stepper.n_modes
        nu = np.asarray(nu, dtype=float).reshape(m, 6)
        eta = np.asarray(eta, dtype=float).reshape(m, k)
        eta_dot = np.asarray(eta_dot, dtype=float).reshape(m, k)
        W = np.asarray(wrench, dtype=float).reshape(m, 6)
        nl, nc = self._nl, self._nc
        res = {}
        if nl:
            loads = np.stack([self._loads_row(p[i], q[i], nu[i], eta[i], eta_dot[i], W[i])
                              for i in range(m)]).reshape(m, nl, nc)
            res['loads'] = loads
            res['stress'] = outer_fibre_stress(loads, self.stress_factor)
        else:
            res['loads'] = np.zeros((m, 0, nc))
            res['stress'] = np.zeros((m, 0))
        ns = len(self.sensor_stations)
        if ns:
            res['sensor'] = np.stack([self.sensor_matrix @ eta[i]
                                      for i in range(m)]).reshape(m, ns, -1)
        else:
            res['sensor'] = np.zeros((m, 0, len(self.sensor_components)))
        return res

    def sensor_poses(self, sensor: np.ndarray) -> np.ndarray:
        """(m, n_sensor, 7) poses [x, y, z, qx, qy, qz, qw] in ``base_link`` of sections."""
        m, ns = sensor.shape[:2]
        pos = sensor[:, :, :3].copy()
        pos[:, :, 0] += self.sensor_x[None, :]
        quat = rotation_vector_quaternion(sensor[:, :, 3:].reshape(-1, 3)).reshape(m, ns, 4)
        return np.concatenate([pos, quat], axis=2)


class FamilyStructuralOutputs(StructuralOutputs):
    """
    :class:`..loads.structural.StructuralOutputs` of a family run: the same parameters and steps.

    ``evaluate`` and ``marker_geometry`` take the positions ``p`` of the rows (keyword).
    """

    MODEL = FamilyStructuralModel

    def __init__(self, stepper, *, section_radius_m=None, youngs_modulus_pa=None) -> None:
        super().__init__(stepper, section_radius_m=section_radius_m,
                         youngs_modulus_pa=youngs_modulus_pa)
        # the stations and the markers of one row share its accelerations (a function of the
        # row alone: the same numbers whichever model computes them)
        self.markers._memo = self.model._memo

    def evaluate(self, q, nu, eta, eta_dot, wrench, *, p=None) -> dict[str, np.ndarray]:
        """Station loads, stress and sensor poses of the rows at positions ``p`` (m, 3)."""
        out = self.model.evaluate(p, q, nu, eta, eta_dot, wrench)
        out['poses'] = self.model.sensor_poses(out['sensor'])
        return out

    def marker_geometry(self, q, nu, eta, eta_dot, wrench, *, p=None) -> dict[str, np.ndarray]:
        """Deformed axis and |bending moment| (:meth:`.StructuralOutputs.marker_geometry`)."""
        o = self.markers.evaluate(p, q, nu, eta, eta_dot, wrench)
        return self._marker_arrays(o)

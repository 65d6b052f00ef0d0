"""
Manoeuvring loads on a flexible hull, on strips along the beam (doc/design.md §4.1).

Data: a :class:`.hydrodynamics.HullHydrodynamics` (strips, axial drag, hull lift, fins).
Everything that does not depend on the state is precomputed by :class:`VehicleLoads`.

Kinematics. Strip i has its centre at r_i = (x_i, 0, z_a) on the hull axis (z_a =
``axis_z_m``). Its velocity relative to the water, in the body frame, is

    v_i = v + ω × r_i + e_i − Rᵀ v_c,    e_i = Σ_k ψ_k(x_i) η̇_k,

with e_i the elastic velocity of the section (translations u, v, w of the retained wet modes
interpolated with the beam's own shape functions, :func:`..modal.beam.interpolate`) and v_c the
ocean current (world ENU). Its axial part is u_r = v_i,x, its normal part v_n = (v_i,y, v_i,z).

Loads (right-hand side, body frame, per strip / station):

* cross-flow drag (Hoerner 1965 ch. 3; Allen & Perkins 1951, the viscous cross-flow term):
  f_n,i = −½ ρ C_dc,i D_i ℓ_i |v_n| v_n  (D_i = 2 r_i);
* axial drag (Fossen 2021 §8.4.2): X = −½ ρ C_d A_ref |u_r| u_r, spread over the strips in
  proportion to their wetted surface π D_i ℓ_i, each strip with its own u_r;
* hull lift (Jorgensen 1977, NASA TR R-474, the slender-body normal force): a force normal
  to the axis −½ ρ C_L,h A_h u_r v_n at ``hull_lift_x_m``;
* fins (:class:`.hydrodynamics.Fin`): with the fin normal n, u_f = v_f,x and w_f = v_f · n
  the flow components in the plane of x and n, V² = u_f² + w_f², the angle of attack
  α = atan2(w_f, |u_f|) (a fin in reverse flow still opposes its normal velocity), the lift
  coefficient C_L = a · clip(α, ±α_stall) (held at its stall value beyond), lift
  −½ ρ A V² C_L along n and drag ½ ρ A V² (c_d0 + C_L² / (π e AR)) against the in-plane
  relative velocity (Fossen 2021 §9.5, the lift and drag of a control surface).

Every load acts at a point of the beam axis (strip centre or station), so its consistent
nodal loads are those of a point force, :func:`..modal.beam.point_load_matrix` P(x), and

* its rigid resultant about the origin is exactly [f, r × f] (Tᵀ P(x) = [I; S(r)] because the
  interpolation reproduces rigid motions; checked in the tests), summed here directly;
* its generalized force on mode k is ψ_kᵀ P(x) f = ψ_k,u(x) f_x + ψ_k,v(x) f_y + ψ_k,w(x) f_z,
  the same interpolation rows that give the elastic velocity (so the strip damping matrix
  Yᵀ diag(c) Y is symmetric and non-negative).

One implementation. :meth:`VehicleLoads.point_forces` evaluates these formulas for m states
at once, every strip and fin side by side: the Python stepper calls it for one state per
RKMK4 stage (:meth:`..dynamics.stepper.Stepper.load_terms` too), the structural outputs for many
(:mod:`.structural`), and the water-exit stepper with each point's wetted share
(:meth:`VehicleLoads.wetted_share`); its iteration matrix is assembled from this module's
linear maps and :meth:`VehicleLoads.force_slopes`. The compiled stepper's ``hydro_loads``
(``_blockstep.c``) is the only other copy, tested against this one bit for bit
(test/core/loads/test_vehicle_loads_c_kernel.py).

Summation order. The rigid sums and the modal dot products are accumulated left to right
(``np.add.accumulate`` is sequential), exactly as ``_blockstep.c`` loops, and the fins'
angle of attack is the C library's atan2, so the compiled stepper is bit-identical with the
loads on. Core layer: numpy only.
"""
from __future__ import annotations

import math

import numpy as np

from ..modal.beam import interpolate

__all__ = ['VehicleLoads', 'TERMS', 'body_current']

# the debug terms of :meth:`..dynamics.stepper.Stepper.load_terms`, in order
TERMS = ('buoyancy', 'gravity', 'drag', 'cross_flow', 'hull_lift', 'fins', 'command')


def body_current(q, vc) -> tuple[float, float, float]:
    """Return Rᵀ(q) v_c, the world current ``vc`` in body axes (any non-zero q, floats)."""
    qx, qy, qz, qw = q
    cx, cy, cz = vc
    s = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw)
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    xw, yw, zw = qx * qw, qy * qw, qz * qw
    return ((1.0 - s * (yy + zz)) * cx + s * (xy + zw) * cy + s * (xz - yw) * cz,
            s * (xy - zw) * cx + (1.0 - s * (xx + zz)) * cy + s * (yz + xw) * cz,
            s * (xz + yw) * cx + s * (yz - xw) * cy + (1.0 - s * (xx + yy)) * cz)


# atan2 of the C library, elementwise (numpy's own may differ in the last bit, e.g. its
# AVX-512 kernels): the fins' angle of attack is then the compiled stepper's
_ATAN2 = np.frompyfunc(math.atan2, 2, 1)


# running sums, left to right (what np.cumsum calls, without its dispatch)
_ACC = np.add.accumulate


def _seqdot(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return A @ b summed left to right along the rows (the order of the C loops)."""
    if A.shape[1] == 0:
        return np.zeros(A.shape[0])
    return _ACC(A * b, axis=1)[:, -1]


class VehicleLoads:
    """
    Precomputed strip and station tables of one hull and one retained modal basis.

    Parameters
    ----------
    hydro : HullHydrodynamics
    nodes_x : ndarray, shape (n,)
        Beam nodes (body x, m).
    beam_model : str
    props : BeamProperties
    psi : ndarray, shape (6n, k)
        Retained wet mode shapes.

    Attributes
    ----------
    rows : ndarray, shape (3m + 3 + 3 n_f, k)
        Modal interpolation rows ψ_d(x) of the load points: strip u (m), strip v (m),
        strip w (m), the hull-lift station (u, v, w), each fin (u, v, w). ``rows @ η̇`` is the
        elastic velocity of every load point; ``rowsᵀ f`` the generalized force of the loads
        ``f`` in the same order.

    """

    def __init__(self, hydro, nodes_x, beam_model: str, props, psi: np.ndarray) -> None:
        x = np.asarray(nodes_x, dtype=float)
        lo, hi = float(x[0]), float(x[-1])
        self.hydro = hydro
        rho = float(hydro.density_kg_m3)
        sx = np.asarray(hydro.strip_x_m, dtype=float)
        if sx.size and (sx.min() < lo - 1e-9 or sx.max() > hi + 1e-9):
            raise ValueError(f'hydrodynamics: strip stations must lie in the body [{lo:g}, '
                             f'{hi:g}] m, got [{sx.min():g}, {sx.max():g}]')
        for f in hydro.fins:
            if not lo - 1e-9 <= f.x_m <= hi + 1e-9:
                raise ValueError(f'fin {f.name}: x_m {f.x_m:g} m is outside the body '
                                 f'[{lo:g}, {hi:g}] m')
        if hydro.hull_lift_area_m2 > 0 and not lo - 1e-9 <= hydro.hull_lift_x_m <= hi + 1e-9:
            raise ValueError(f'hydrodynamics: hull_lift_x_m {hydro.hull_lift_x_m:g} m is '
                             f'outside the body [{lo:g}, {hi:g}] m')
        self.m = int(sx.size)
        self.n_fins = len(hydro.fins)
        self.strip_x = np.clip(sx, lo, hi)
        self.za = float(hydro.axis_z_m)
        D = np.asarray(hydro.strip_diameter_m, dtype=float)
        ell = np.asarray(hydro.strip_length_m, dtype=float)
        # cross flow: ½ ρ C_dc D ℓ per strip (N / (m/s)²)
        self.kc = 0.5 * rho * np.asarray(hydro.strip_cdc, dtype=float) * D * ell
        # axial drag: ½ ρ C_d A_ref spread by wetted surface π D ℓ
        wet = np.pi * D * ell
        share = wet / wet.sum() if wet.sum() > 0 else np.full(self.m, 1.0 / max(self.m, 1))
        self.ka = 0.5 * rho * hydro.axial_cd * hydro.axial_area_m2 * share
        # hull lift: ½ ρ C_L,h A_h at x_h
        self.xh = float(min(max(hydro.hull_lift_x_m, lo), hi))
        self.kh = 0.5 * rho * hydro.hull_lift_coefficient * hydro.hull_lift_area_m2
        # fins: (x, n_y, n_z, ½ρA, a, α_stall, c_d0, 1/(π e AR))
        fins = []
        for f in hydro.fins:
            n = f.normal
            fins.append((float(min(max(f.x_m, lo), hi)), float(n[1]), float(n[2]),
                         0.5 * rho * f.area_m2, float(f.lift_slope_per_rad),
                         math.radians(f.stall_deg), float(f.cd0),
                         1.0 / (math.pi * f.efficiency * f.aspect_ratio)))
        self.fins = tuple(fins)
        # the same, one array per quantity (n_f,), the fins side by side
        self.fin_table = tuple(np.array([fn[i] for fn in fins], dtype=float) for i in range(8))
        # every load point's station: the strips, the hull-lift station, the fins
        self.point_x = np.concatenate([self.strip_x, [self.xh], self.fin_table[0]])
        self.n_points = int(self.point_x.size)
        # a strip's tail end and 1 / its length (its wetted share, :meth:`wetted_share`)
        self.strip_lo = self.strip_x - 0.5 * ell
        self.strip_inv = 1.0 / np.where(ell > 0, ell, 1.0)
        # modal interpolation rows of every load point
        pts = np.concatenate([self.strip_x, [self.xh], [fn[0] for fn in fins]])
        f = interpolate(x, pts, beam_model, props)
        Y = {d: f[d] @ psi for d in ('u', 'v', 'w')}                  # (m + 1 + nf, k)
        m = self.m
        parts = [Y['u'][:m], Y['v'][:m], Y['w'][:m]]
        for j in range(m, m + 1 + self.n_fins):
            parts.append(np.vstack([Y['u'][j], Y['v'][j], Y['w'][j]]))
        self.rows = np.ascontiguousarray(np.vstack(parts), dtype=float)
        self.rows.setflags(write=False)
        self.rows_t = np.ascontiguousarray(self.rows.T)
        self.rows_t.setflags(write=False)
        self.k = int(psi.shape[1])
        self.n_rows = int(self.rows.shape[0])
        # the span [lo, hi) of the non-zero entries of each row: a mode that does not move
        # a load point in a direction (a lateral mode, axially) is a run of exact zeros,
        # which the compiled stepper skips (the sums of the remaining entries are unchanged)
        nz = self.rows != 0.0
        cols = np.arange(self.k)
        any_nz = nz.any(axis=1)
        lo = np.where(any_nz, np.where(nz, cols, self.k).min(axis=1, initial=self.k), 0)
        hi = np.where(any_nz, np.where(nz, cols + 1, 0).max(axis=1, initial=0), 0)
        self.row_span = np.ascontiguousarray(np.stack([lo, hi], axis=1), dtype=np.int64)
        self.row_span.setflags(write=False)

    # ------------------------------------------------------------------ evaluation
    def elastic_velocity(self, eta_dot: np.ndarray) -> np.ndarray:
        """
        Elastic velocity ``rows @ η̇`` of every load point, summed left to right.

        ``eta_dot`` (k,) gives (n_rows,); (m, k), m states, gives (m, n_rows), each row the
        same bits as alone.
        """
        ed = np.asarray(eta_dot, dtype=float)
        if ed.ndim == 1:
            return _seqdot(self.rows, ed)
        if self.k == 0:
            return np.zeros((ed.shape[0], self.n_rows))
        return _ACC(self.rows[None, :, :] * ed[:, None, :], axis=2)[:, :, -1]

    def wetted_share(self, x_w: float) -> np.ndarray:
        """
        Wetted share of every load point (n_points,) below the waterline station ``x_w``.

        A strip counts by the fraction of its length aft of x_w, (x_w − its tail end) / ℓ
        clipped to [0, 1]; the hull-lift station and the fins (points) by 1 at or aft of x_w,
        else 0. The weight multiplies the point's coefficient in :meth:`point_forces`.
        """
        wt = np.empty(self.n_points)
        m = self.m
        s = wt[:m]
        np.multiply(x_w - self.strip_lo, self.strip_inv, out=s)
        np.maximum(s, 0.0, out=s)
        np.minimum(s, 1.0, out=s)
        wt[m:] = self.point_x[m:] <= x_w
        return wt

    def relative_velocity(self, q, nu, e, vc) -> np.ndarray:
        """
        Velocity relative to the water (m, n_rows) of every load point, in the order of rows.

        ``q`` (m, 4) attitudes, ``nu`` (m, 6) body velocities, ``e`` (m, n_rows) elastic
        velocities of the load points, ``vc`` the world current (3,): v + ω × r + e − Rᵀv_c
        at r = (x, 0, z_a) (module docstring). Affine in [ν, η̇]: its Jacobian is this
        function of unit velocities (``ExitStepper`` assembles its iteration matrix so).
        """
        q = np.asarray(q, dtype=float).reshape(-1, 4)
        ms = q.shape[0]
        nu = np.asarray(nu, dtype=float).reshape(ms, 6)
        e = np.asarray(e, dtype=float).reshape(ms, self.n_rows)
        m, za = self.m, self.za
        # the rigid part per state: floats for one state (the Python stepper's stages),
        # columns (m, 1) for many; the same IEEE operations either way
        if ms == 1:
            qs, ns = q[0].tolist(), nu[0].tolist()
        else:
            qs, ns = q.T[:, :, None], nu.T[:, :, None]
        cbx, cby, cbz = body_current(qs, vc)
        u, v, w, p, qr, r = ns
        ax = u + qr * za - cbx
        ay = v - p * za - cby
        az = w - cbz
        V = np.empty((ms, self.n_rows))
        x = self.strip_x
        np.add(e[:, :m], ax, out=V[:, :m])
        V[:, m:2 * m] = x * r + ay + e[:, m:2 * m]
        V[:, 2 * m:3 * m] = x * (-qr) + az + e[:, 2 * m:3 * m]
        j = 3 * m
        xp = self.point_x[m:]                  # the hull-lift station and the fins
        V[:, j::3] = ax + e[:, j::3]
        V[:, j + 1::3] = ay + r * xp + e[:, j + 1::3]
        V[:, j + 2::3] = az - qr * xp + e[:, j + 2::3]
        return V

    def _coefficients(self, wet) -> tuple:
        """(½ρC_dA share, ½ρC_dc D ℓ, ½ρC_L,h A_h, ½ρA of the fins), weighted by ``wet``."""
        if wet is None:
            return self.ka, self.kc, self.kh, self.fin_table[3]
        m = self.m
        wet = np.asarray(wet, dtype=float)
        return (self.ka * wet[:m], self.kc * wet[:m], self.kh * float(wet[m]),
                self.fin_table[3] * wet[m + 1:])

    def forces_of_velocity(self, V: np.ndarray, wet=None) -> np.ndarray:
        """
        Load-point forces (m, n_rows) of the relative velocities ``V`` (m, n_rows).

        The formulas of the module docstring, every strip and fin side by side; ``wet``
        (n_points,) weights each point's coefficient (:meth:`wetted_share`; None: all wet).
        The fins' angle of attack is the C library's atan2 (:data:`math.atan2`), so the
        forces are those of the compiled stepper bit for bit.
        """
        ka, kc, kh, kf = self._coefficients(wet)
        m = self.m
        ms = V.shape[0]
        f = np.empty((ms, self.n_rows))
        vx = V[:, :m]
        vy = V[:, m:2 * m]
        vz = V[:, 2 * m:3 * m]
        f[:, :m] = -(ka * np.abs(vx) * vx)
        s = np.sqrt(vy * vy + vz * vz) * kc
        f[:, m:2 * m] = -(s * vy)
        f[:, 2 * m:3 * m] = -(s * vz)
        j = 3 * m
        kk = kh * V[:, j]
        f[:, j] = 0.0
        f[:, j + 1] = -(kk * V[:, j + 1])
        f[:, j + 2] = -(kk * V[:, j + 2])
        j += 3
        if self.n_fins:
            _, ny, nz, _, a, stall, cd0, ind = self.fin_table
            fux = V[:, j::3]
            wf = V[:, j + 1::3] * ny + V[:, j + 2::3] * nz
            V2 = fux * fux + wf * wf
            alpha = _ATAN2(wf, np.abs(fux)).astype(float)
            alpha = np.minimum(np.maximum(alpha, -stall), stall)
            cl = a * alpha
            kd = kf * np.sqrt(V2) * (cd0 + cl * cl * ind)
            Fn = -(kf * V2 * cl) - kd * wf
            f[:, j::3] = -(kd * fux)
            f[:, j + 1::3] = Fn * ny
            f[:, j + 2::3] = Fn * nz
        return f

    def force_slopes(self, V: np.ndarray, wet=None) -> np.ndarray:
        """
        Return the diagonal ∂f_r/∂V_r (m, n_rows) of :meth:`forces_of_velocity`, approximate.

        Exact for the axial strip drag (−2k|v_x|) and for each normal component's own
        direction (−k (|v_n| + v_y²/|v_n|)); the hull lift's ∂f/∂v_n = −k_h v_x (its v_x
        dependence left out); the normal-drag coupling and the fins are left out (0). For
        an iteration matrix, which only has to be close to the Jacobian.
        """
        ka, kc, kh, _ = self._coefficients(wet)
        m = self.m
        D = np.zeros(V.shape)
        vx = V[:, :m]
        vy = V[:, m:2 * m]
        vz = V[:, 2 * m:3 * m]
        sx = np.abs(vx)
        sn = np.sqrt(vy * vy + vz * vz)
        safe_x = np.where(sx > 0.0, sx, 1.0)
        safe_n = np.where(sn > 0.0, sn, 1.0)
        D[:, :m] = -ka * (sx + vx * vx / safe_x)
        D[:, m:2 * m] = -kc * (sn + vy * vy / safe_n)
        D[:, 2 * m:3 * m] = -kc * (sn + vz * vz / safe_n)
        j = 3 * m
        D[:, j + 1] = D[:, j + 2] = -(kh * V[:, j])
        return D

    def point_forces(self, q, nu, e, vc, wet=None) -> np.ndarray:
        """
        Load-point forces (m, n_rows) of m states, in the order of :attr:`rows`.

        :meth:`relative_velocity` then :meth:`forces_of_velocity`: the one implementation of
        the loads, for the Python stepper (one state per RKMK4 stage), the structural
        outputs (many states) and the water-exit stepper (with ``wet``); the compiled
        stepper's ``hydro_loads`` is tested against it.
        """
        return self.forces_of_velocity(self.relative_velocity(q, nu, e, vc), wet)

    def resultants(self, f: np.ndarray) -> np.ndarray:
        """
        Rigid resultant about the origin of each term, (m, 4, 6): axial, cross, hull, fins.

        [F, r × F] of the load-point forces ``f`` (m, n_rows), each sum left to right (the
        fins' from 0.0), as the compiled stepper sums them.
        """
        f = np.asarray(f, dtype=float)
        ms = f.shape[0]
        m, za, x = self.m, self.za, self.strip_x
        T = np.zeros((ms, 4, 6))
        # the strips: Σf_x, Σf_y, Σf_z, then Σx f_y, Σx f_z, each left to right
        if m:
            fs = f[:, :3 * m].reshape(ms, 3, m)
            s5 = _ACC(np.concatenate([fs, x * fs[:, 1:]], axis=1), axis=2)[:, :, -1]
        else:
            s5 = np.zeros((ms, 5))
        T[:, 0, 0] = s5[:, 0]
        T[:, 0, 4] = za * s5[:, 0]
        T[:, 1, 1:3] = s5[:, 1:3]
        T[:, 1, 3] = -(za * s5[:, 1])
        T[:, 1, 4] = -s5[:, 4]
        T[:, 1, 5] = s5[:, 3]
        # the hull lift (no axial force)
        j = 3 * m
        h = f[:, j + 1:j + 3]
        xh = self.xh
        T[:, 2, 1:3] = h
        T[:, 2, 3] = -(za * h[:, 0])
        T[:, 2, 4] = -(xh * h[:, 1])
        T[:, 2, 5] = xh * h[:, 0]
        # the fins, summed from 0.0 (a leading zero row): t = 0.0; t += each fin's
        nf = self.n_fins
        if nf:
            P = f[:, j + 3:].reshape(ms, nf, 3)
            xf = self.fin_table[0]
            per = np.zeros((ms, nf + 1, 6))
            per[:, 1:, :3] = P
            per[:, 1:, 3] = -(za * P[:, :, 1])
            per[:, 1:, 4] = za * P[:, :, 0] - xf * P[:, :, 2]
            per[:, 1:, 5] = xf * P[:, :, 1]
            T[:, 3] = _ACC(per, axis=1)[:, -1]
        return T

    def resultant(self, f: np.ndarray) -> np.ndarray:
        """Return the sum of the terms (m, 6): the total rigid resultant of the forces."""
        T = self.resultants(f)
        return ((T[:, 0] + T[:, 1]) + T[:, 2]) + T[:, 3]

    def wrench(self, q, nu, e, vc) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(f, τ)`` of m states: the load-point forces and their resultant (m, 6)."""
        f = self.point_forces(q, nu, e, vc)
        return f, self.resultant(f)

    def generalized_force(self, f: np.ndarray) -> np.ndarray:
        """
        Generalized force ``rowsᵀ f`` of the load-point forces, summed left to right.

        ``f`` (n_rows,) gives (k,); (m, n_rows) gives (m, k).
        """
        f = np.asarray(f, dtype=float)
        if f.ndim == 1:
            return _seqdot(self.rows_t, f)
        if self.n_rows == 0:
            return np.zeros((f.shape[0], self.k))
        return _ACC(self.rows_t[None, :, :] * f[:, None, :], axis=2)[:, :, -1]

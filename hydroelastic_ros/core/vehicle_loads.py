"""
Manoeuvring loads on a flexible hull, on strips along the beam (doc/design.md §4.1).

Data: a :class:`.hydrodynamics.HullHydrodynamics` (strips, axial drag, hull lift, fins).
Everything that does not depend on the state is precomputed by :class:`VehicleLoads`.

Kinematics. Strip i has its centre at r_i = (x_i, 0, z_a) on the hull axis (z_a =
``axis_z_m``). Its velocity relative to the water, in the body frame, is

    v_i = v + ω × r_i + e_i − Rᵀ v_c,    e_i = Σ_k ψ_k(x_i) η̇_k,

with e_i the elastic velocity of the section (translations u, v, w of the retained wet modes
interpolated with the beam's own shape functions, :func:`.beam.interpolate`) and v_c the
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
nodal loads are those of a point force, :func:`.beam.point_load_matrix` P(x), and

* its rigid resultant about the origin is exactly [f, r × f] (Tᵀ P(x) = [I; S(r)] because the
  interpolation reproduces rigid motions; checked in the tests), summed here directly;
* its generalized force on mode k is ψ_kᵀ P(x) f = ψ_k,u(x) f_x + ψ_k,v(x) f_y + ψ_k,w(x) f_z,
  the same interpolation rows that give the elastic velocity (so the strip damping matrix
  Yᵀ diag(c) Y is symmetric and non-negative).

Summation order. The rigid sums and the modal dot products are accumulated left to right
(``np.cumsum`` is sequential), exactly as ``_blockstep.c`` loops, so the compiled stepper is
bit-identical with the loads on. Core layer: numpy only.
"""
from __future__ import annotations

import math

import numpy as np

from .beam import interpolate

__all__ = ['VehicleLoads', 'TERMS', 'body_current']

# the debug terms of :meth:`.stepper.Stepper.load_terms`, in order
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


def _seqdot(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return A @ b summed left to right along the rows (the order of the C loops)."""
    if A.shape[1] == 0:
        return np.zeros(A.shape[0])
    return np.cumsum(A * b, axis=1)[:, -1]


def _seqsum(a: np.ndarray) -> float:
    """Return the left-to-right sum of ``a`` (0.0 if empty)."""
    return float(np.cumsum(a)[-1]) if a.size else 0.0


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
        """Elastic velocity of every load point, ``rows @ η̇`` (left-to-right sums)."""
        return _seqdot(self.rows, np.asarray(eta_dot, dtype=float))

    def forces(self, q, nu, e: np.ndarray, vc) -> tuple:
        """
        Evaluate every load term at attitude ``q``, velocity ``nu``, elastic velocity ``e``.

        Returns ``(f, terms)``: ``f`` (n_rows,) the load-point forces in the order of
        :attr:`rows`, and ``terms`` the rigid resultants about the origin (6-tuples of
        floats) ``(axial, cross, hull, fins)``.
        """
        m, za = self.m, self.za
        u, v, w, p, qr, r = nu
        cbx, cby, cbz = body_current(q, vc)
        ax = u + qr * za - cbx
        ay = v - p * za - cby
        az = w - cbz
        out = np.empty(self.n_rows)
        x = self.strip_x
        # strips
        vx = e[:m] + ax
        vy = x * r
        vy += ay
        vy += e[m:2 * m]
        vz = x * (-qr)
        vz += az
        vz += e[2 * m:3 * m]
        fx = out[:m]
        np.multiply(self.ka, np.abs(vx), out=fx)
        fx *= vx
        np.negative(fx, out=fx)
        s = np.sqrt(vy * vy + vz * vz)
        s *= self.kc
        fy = out[m:2 * m]
        fz = out[2 * m:3 * m]
        np.multiply(s, vy, out=fy)
        np.negative(fy, out=fy)
        np.multiply(s, vz, out=fz)
        np.negative(fz, out=fz)
        sfx, sfy, sfz = _seqsum(fx), _seqsum(fy), _seqsum(fz)
        sxfy, sxfz = _seqsum(x * fy), _seqsum(x * fz)
        axial = (sfx, 0.0, 0.0, 0.0, za * sfx, 0.0)
        cross = (0.0, sfy, sfz, -(za * sfy), -sxfz, sxfy)
        # hull lift
        j = 3 * m
        xh = self.xh
        hx = ax + e[j]
        hy = ay + r * xh + e[j + 1]
        hz = az - qr * xh + e[j + 2]
        kk = self.kh * hx
        Fy = -(kk * hy)
        Fz = -(kk * hz)
        out[j] = 0.0
        out[j + 1] = Fy
        out[j + 2] = Fz
        hull = (0.0, Fy, Fz, -(za * Fy), -(xh * Fz), xh * Fy)
        # fins
        t0 = t1 = t2 = t3 = t4 = t5 = 0.0
        j += 3
        for xf, ny, nz, kf, a, stall, cd0, ind in self.fins:
            fux = ax + e[j]
            fuy = ay + r * xf + e[j + 1]
            fuz = az - qr * xf + e[j + 2]
            wf = fuy * ny + fuz * nz
            V2 = fux * fux + wf * wf
            alpha = math.atan2(wf, abs(fux))
            if alpha > stall:
                alpha = stall
            elif alpha < -stall:
                alpha = -stall
            cl = a * alpha
            cd = cd0 + cl * cl * ind
            kd = kf * math.sqrt(V2) * cd
            Fx = -(kd * fux)
            Fn = -(kf * V2 * cl) - kd * wf
            Fy = Fn * ny
            Fz = Fn * nz
            out[j] = Fx
            out[j + 1] = Fy
            out[j + 2] = Fz
            t0 += Fx
            t1 += Fy
            t2 += Fz
            t3 += -(za * Fy)
            t4 += za * Fx - xf * Fz
            t5 += xf * Fy
            j += 3
        return out, (axial, cross, hull, (t0, t1, t2, t3, t4, t5))

    def wrench(self, q, nu, e: np.ndarray, vc) -> tuple:
        """Return ``(f, τ)``: the load-point forces and their total rigid resultant (6 floats)."""
        f, (a, c, h, fi) = self.forces(q, nu, e, vc)
        return f, tuple(((a[i] + c[i]) + h[i]) + fi[i] for i in range(6))

    def generalized_force(self, f: np.ndarray) -> np.ndarray:
        """Generalized force ``rowsᵀ f`` of the load-point forces (left-to-right sums)."""
        return _seqdot(self.rows_t, f)

#!/usr/bin/env python3
"""
Reconstruct the seed paper's example structure by a systematic search.

The targets are the paper's §3, Tables 1–2 and Figs. 5, 7, 8; the result is written to
``config/paper_body.yaml``.

    .venv/bin/python scripts/calibrate_paper_body.py [--quick] [--write] [--seed N]

What is searched (everything else is fixed by the paper; see doc/paper_body.md):

* geometry: R = 0.25 m cylinder, 0.2 m cone nose, L = 3.3 m, flat tail (fixed);
* E = 9.8e9 Pa, ν = 0.3 (fixed); beam model euler | timoshenko (both searched);
* wall thickness t(x): piecewise linear through 3 stations (tail, mid-body, nose);
* the shell's own mass 2πr t ρ_shell with ρ_shell = 1600 kg/m³ (a chopped-glass GRP, which
  is what E ≈ 10 GPa suggests), distributed;
* the equipment: a distributed part (piecewise linear through 5 control values) plus three
  lumped masses (position and mass free), all scaled so the total is the paper's 612.5 kg.

The station mass of the paper's Fig. 5 is read as the mass of a 0.1 m strip of the body
(33 strips) including any lumped mass inside it; it must not exceed 54.7 kg, and more than
half of the mass must sit in the back half (x < L/2, x from the tail).

Objective: weighted least squares of the targets, each residual divided by its acceptance
tolerance (so |r| <= 1 is a pass): dry frequencies (10 %), wet/dry ratios of Cases A and B
(±0.05; Case B with the paper's assumption free_surface = none), the mid-body C_a(x) plateau
of wet bending 1 and 2 (±0.03 around 0.98 and 0.95), plus hinge penalties for the Case A order
switch, the 54.7 kg station cap and the back-half mass. The translation C_a of Table 2 depends
on the geometry only and is reported, not searched.

Speed: the fluid enters through the panel operator G = −ρ c_m (S D⁻¹)ᵀ diag(r ds), built once
per immersion; the beam-DOF added mass is Bᵀ G B with B the surface normal velocity of the
beam shape functions (rebuilt per design, since the Timoshenko shape functions depend on the
section), exactly what :func:`hydroelastic_ros.core.modal.added_mass.beam_added_mass` computes. The
final design is re-run through the package's own ``solve_modes`` as a check.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import time

# one BLAS thread: the matrices are small (134 × 134), and threaded BLAS on a shared 2-core
# machine makes each eigensolve ~40× slower
for _v in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_v, '1')

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydroelastic_ros.core.modal.added_mass import FluidProblem, plane_dofs  # noqa: E402
from hydroelastic_ros.core.modal.beam import (_GAUSS_W, _GAUSS_XI, _bending_shapes,  # noqa
                                              interpolate)
from hydroelastic_ros.core.modal.sections import tube_properties  # noqa: E402
from hydroelastic_ros.io.files.body import parse_body  # noqa: E402
import numpy as np  # noqa: E402
import scipy.linalg as sla  # noqa: E402
from scipy.optimize import differential_evolution, minimize  # noqa: E402

# ------------------------------------------------------------------ fixed data of the paper
L = 3.3
R = 0.25
X_CONE = 3.1
E = 9.8e9
NU = 0.3
G = E / (2 * (1 + NU))
RHO = 1000.0
M_TOTAL = 612.5
M_STATION_MAX = 54.7
STATION = 0.1                 # strip length of a "station" (our reading of Fig. 5)
RHO_SHELL = 1600.0            # assumed laminate density (kg/m³)
KAPPA = None                  # shear coefficient; None = Cowper thin ring (package default)
# interpretation 'stations': the structure is a light shell (its own mass, distributed) plus
# N_STA lumped station masses at x = 0, 0.1, ..., 3.3 m (every 2nd beam node of the 66-element
# mesh), each station (lump + tributary shell) <= 54.7 kg: the paper's "m_sta^i at the i-th
# longitudinal position" read as FE nodal/station masses.
STA_X = np.round(np.linspace(0.0, L, 34), 6)
STA_CTRL = np.linspace(0.0, L, 8)          # control points of the station-mass profile
RHO_EQ_MAX = 4000.0           # plausibility: mean density of a 0.1 m section (kg/m³) at most

GEOMETRY_YAML = """\
name: paper_body
fluid: {density_kg_m3: 1000.0}
geometry:
  segments:
    - {type: flat_end, radius_m: 0.25}
    - {type: cylinder, length_m: 3.1, radius_m: 0.25}
    - {type: cone, length_m: 0.2, radius_end_m: 0.0}
"""

TARGETS = {
    # name: (paper value, tolerance, kind) ; kind 'rel' = relative tolerance
    'f_dry_bend1': (52.5, 0.10, 'rel'),
    'f_dry_bend2': (114.6, 0.10, 'rel'),
    'f_dry_bend3': (168.7, 0.10, 'rel'),
    'f_dry_axial1': (98.0, 0.10, 'rel'),
    'A_ratio_bend1': (0.67, 0.05, 'abs'),
    'A_ratio_bend2': (0.74, 0.05, 'abs'),
    'A_ratio_bend3': (0.74, 0.05, 'abs'),
    'A_ratio_axial1': (1.00, 0.05, 'abs'),
    'B_ratio_bend1': (0.90, 0.05, 'abs'),
    'B_ratio_bend2': (0.88, 0.05, 'abs'),
    'B_ratio_bend3': (0.96, 0.05, 'abs'),
    'B_ratio_axial1': (1.00, 0.05, 'abs'),
    'A_plateau_bend1': (0.98, 0.03, 'abs'),
    'A_plateau_bend2': (0.95, 0.03, 'abs'),
}
WEIGHTS = {k: 1.0 for k in TARGETS}
# second pass: the far misses (judged physical, see doc) get a small weight; everything
# else must pass, enforced by a hinge at |r| = 0.9 on top of the plain least squares.
FAR = ('A_ratio_axial1', 'B_ratio_bend1', 'B_ratio_bend3', 'A_plateau_bend1', 'A_plateau_bend2')
HINGE = {'on': True, 'w': 30.0, 'at': 0.9, 'far_w': 0.05}

# the first-pass result (strips, Cowper, plain least squares; --search --plateau-weight 0.2)
Z_FIRST = [2.396814, 11.932677, 18.955988, 0.935793, 0.190493, 0.046481, 0.059659, 0.68098,
           1.21414, 0.036128, 3.049885, 0.038066, 0.193899, 0.000169]
# the stored (shipped) result of the second pass: stations reading, Cowper κ
# (--search --interpretation stations --workers 1 --maxiter 40 --popsize 10, then polished)
Z_SECOND = [1.553394, 11.621834, 8.988084, 0.804986, 0.996993, 0.029384, 0.050362, 0.0, 0.0,
            0.825561, 0.0]
STORED = {'interpretation': 'stations', 'kappa': None, 'z': Z_SECOND}
Z_FINAL = STORED['z']

# ------------------------------------------------------------------ design vector
# t at x = 0, L/2, L (mm); equipment weights at 5 stations; 3 × (lumped x, lumped weight)
T_STATIONS = np.array([0.0, L / 2, L])
EQ_STATIONS = np.array([0.0, 0.8, 1.6, 2.4, 3.3])
N_LUMP = 3
NAMES = (['t_tail_mm', 't_mid_mm', 't_nose_mm'] + [f'eq_w{i}' for i in range(len(EQ_STATIONS))]
         + sum(([f'lump{k}_x', f'lump{k}_w'] for k in range(N_LUMP)), []))
BOUNDS = ([(1.5, 20.0)] * 3 + [(0.0, 1.0)] * len(EQ_STATIONS)
          + [(0.05, L - 0.05), (0.0, 1.0)] * N_LUMP)


def _element_mean(f, nodes):
    """4-point Gauss mean over each element (as hydroelastic_ros.io.files.build does)."""
    g, wts = np.polynomial.legendre.leggauss(4)
    a, b = nodes[:-1], nodes[1:]
    xs = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * g[None, :]
    return (f(xs.ravel()).reshape(xs.shape) @ wts) * 0.5


class Design:
    """
    A decoded design vector: beam properties on a fixed node grid.

    t(x) and the distributed mass m(x) are piecewise linear through their stations (exactly
    what the YAML tabulates); the lumped masses sit on grid nodes; everything is scaled so
    the total structural mass is 612.5 kg.
    """

    def __init__(self, z, ev: 'Evaluator'):
        z = np.asarray(z, dtype=float)
        self.z = z
        x = ev.nodes
        ne = len(EQ_STATIONS)
        self.t_nodes = z[0:3] * 1e-3
        wline = z[3:3 + ne]
        lx = z[3 + ne::2]
        lw = z[4 + ne::2]
        self.lump_node = np.clip(np.rint(lx / ev.h).astype(int), 1, len(x) - 2)
        self.lump_x = np.round(x[self.lump_node], 6)
        total_w = float(np.trapezoid(wline, EQ_STATIONS)) + float(lw.sum())
        self.feasible = total_w > 1e-9
        s = M_TOTAL / total_w if self.feasible else 1.0
        self.m_nodes = s * wline                       # kg/m at EQ_STATIONS
        self.lump_mass = s * lw
        t_of = lambda xx: np.interp(xx, T_STATIONS, self.t_nodes)          # noqa: E731
        m_of = lambda xx: np.interp(xx, EQ_STATIONS, self.m_nodes)         # noqa: E731
        self.t = _element_mean(t_of, x)
        self.r = ev.r_el
        self.mass_line = np.maximum(_element_mean(m_of, x), 1e-6)
        self.model = ev.model
        self.props = tube_properties(self.r, self.t, self.mass_line, E=E, G=G, kappa=KAPPA)
        # the shell's own mass must fit inside the distributed mass (plausibility)
        xf = np.linspace(0.0, L, 331)
        rf = ev.meridian.radius(xf)
        tf = t_of(xf)
        shell = RHO_SHELL * np.pi * (rf ** 2 - np.maximum(rf - tf, 0.0) ** 2)
        self.shell_deficit = float(np.max(shell - m_of(xf)))       # kg/m, <= 0 is fine
        self.m_shell = float(np.trapezoid(shell, xf))
        # station masses: 0.1 m strips, distributed + lumped (a lumped mass on a strip edge
        # is split between the two strips)
        edges = np.linspace(0.0, L, int(round(L / STATION)) + 1)
        xx = np.union1d(np.linspace(0.0, L, 3301), EQ_STATIONS)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (m_of(xx[1:]) + m_of(xx[:-1]))
                                               * np.diff(xx))])
        st = np.diff(np.interp(edges, xx, cum))
        # a lumped mass counts wholly in one strip (on a strip edge: the heavier neighbour)
        for xl, ml in zip(self.lump_x, self.lump_mass):
            i = int(np.clip(np.searchsorted(edges, xl - 1e-9) - 1, 0, len(st) - 1))
            if np.isclose(edges, xl, atol=1e-9).any() and i + 1 < len(st) and st[i + 1] > st[i]:
                i += 1
            st[i] += ml
        self.station_mass = st
        self.station_x = 0.5 * (edges[1:] + edges[:-1])
        self.total = float(st.sum())
        self.back_fraction = float(st[self.station_x < L / 2].sum() / self.total)
        self.m_x = EQ_STATIONS
        vol = np.array([_section_volume(ev.meridian, a, b) for a, b in zip(edges[:-1], edges[1:])])
        self.station_density = st / np.maximum(vol, 1e-12)
        self.interpretation = 'strips'


def _section_volume(meridian, a, b, n=21):
    xx = np.linspace(a, b, n)
    return float(np.trapezoid(np.pi * meridian.radius(xx) ** 2, xx))


# mass-line table of the light shell in the 'stations' interpretation (exact at these x,
# linear between, as the YAML tabulates it)
SHELL_X = np.round(np.union1d(np.linspace(0.0, X_CONE, 32), np.linspace(X_CONE, L, 5)), 6)
NAMES_STA = ['t_tail_mm', 't_mid_mm', 't_nose_mm'] + [f'sta_w{i}' for i in range(len(STA_CTRL))]
BOUNDS_STA = [(1.5, 20.0)] * 3 + [(0.0, 1.0)] * len(STA_CTRL)


class StationDesign:
    """
    The 'stations' reading of the paper's structure.

    A light shell (own mass only, distributed) + 34 lumped station masses at x = 0, 0.1,
    ..., 3.3 m whose profile is piecewise linear through 8 control values; station mass =
    lump + tributary shell (±0.05 m), capped at 54.7 kg.
    """

    def __init__(self, z, ev: 'Evaluator'):
        z = np.asarray(z, dtype=float)
        self.z = z
        x = ev.nodes
        self.t_nodes = z[0:3] * 1e-3
        t_of = lambda xx: np.interp(xx, T_STATIONS, self.t_nodes)          # noqa: E731
        rs = ev.meridian.radius(SHELL_X)
        ts = t_of(SHELL_X)
        shell_tab = np.maximum(RHO_SHELL * np.pi * (rs ** 2 - np.maximum(rs - ts, 0.0) ** 2), 0.01)
        self.m_x, self.m_nodes = SHELL_X, shell_tab
        m_of = lambda xx: np.interp(xx, SHELL_X, shell_tab)                 # noqa: E731
        self.t = _element_mean(t_of, x)
        self.r = ev.r_el
        self.mass_line = np.maximum(_element_mean(m_of, x), 1e-6)
        self.model = ev.model
        self.props = tube_properties(self.r, self.t, self.mass_line, E=E, G=G, kappa=KAPPA)
        xf = np.linspace(0.0, L, 3301)
        self.m_shell = float(np.trapezoid(m_of(xf), xf))
        self.shell_deficit = 0.0
        w = np.interp(STA_X, STA_CTRL, z[3:3 + len(STA_CTRL)])
        self.feasible = w.sum() > 1e-9 and self.m_shell < M_TOTAL
        scale = (M_TOTAL - self.m_shell) / w.sum() if self.feasible else 0.0
        self.lump_mass = scale * w
        self.lump_node = np.clip(np.rint(STA_X / ev.h).astype(int), 0, len(x) - 1)
        self.lump_x = STA_X
        lo = np.maximum(STA_X - 0.05, 0.0)
        hi = np.minimum(STA_X + 0.05, L)
        trib = np.array([_seg_int(m_of, a, b) for a, b in zip(lo, hi)])
        self.station_mass = self.lump_mass + trib
        self.station_x = STA_X
        self.total = float(self.lump_mass.sum() + self.m_shell)
        back = STA_X < L / 2
        self.back_fraction = float((self.lump_mass[back].sum() + _seg_int(m_of, 0, L / 2))
                                   / self.total)
        vol = np.array([_section_volume(ev.meridian, a, b) for a, b in zip(lo, hi)])
        self.station_density = self.station_mass / np.maximum(vol, 1e-12)
        self.interpretation = 'stations'


def _seg_int(f, a, b, n=41):
    xx = np.linspace(a, b, n)
    return float(np.trapezoid(f(xx), xx))


INTERP = {'mode': 'strips'}


def make_design(z, ev):
    return (StationDesign if INTERP['mode'] == 'stations' else Design)(z, ev)


class Evaluator:
    """Fast dry/wet frequencies of a design, for one beam model."""

    def __init__(self, model: str, n_elem: int = 66, n_panels: int = 320):
        self.model = model
        body = parse_body(GEOMETRY_YAML)
        self.meridian = body.meridian
        self.nodes = np.linspace(0.0, L, n_elem + 1)
        self.h = L / n_elem
        g, wts = np.polynomial.legendre.leggauss(4)
        a, b = self.nodes[:-1], self.nodes[1:]
        xs = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * g[None, :]
        self.r_el = (self.meridian.radius(xs.ravel()).reshape(xs.shape) @ wts) * 0.5
        n = len(self.nodes)
        self.n = n
        self.gz = plane_dofs(n)['bending_z']
        self.gu = plane_dofs(n)['axial']
        self.cases = {}
        for name, xw, fs in (('A', None, 'none'), ('B_none', L / 2, 'none'),
                             ('B_phi_zero', L / 2, 'phi_zero')):
            prob = FluidProblem(meridian=self.meridian, rho=RHO, x_waterline=xw, free_surface=fs)
            bem, panels = prob.solver(n_panels)
            bem.assemble()
            wq = panels.rc * panels.ds
            ops = {}
            for m, c in ((0, 2 * np.pi), (1, np.pi)):
                S, _ = bem.influence(m)
                P = S @ sla.lu_solve(bem._lu[m], np.eye(panels.n))   # phi = P b
                ops[m] = (P, -RHO * c * P.T * wq[None, :])            # raw A = Bᵀ G B
            xq = np.clip(panels.xc, self.nodes[0], self.nodes[-1])
            fu = interpolate(self.nodes, xq, 'euler', None)['u'][:, self.gu]
            bu = fu * panels.nx[:, None]
            Au = bu.T @ ops[0][1] @ bu
            self.cases[name] = dict(panels=panels, P1=ops[1][0], G1=ops[1][1],
                                    Au=0.5 * (Au + Au.T), xq=xq)

    # -------------------------------------------------------------- structure matrices
    def beam_matrices(self, d: Design):
        p = d.props
        h = np.diff(self.nodes)
        timo = self.model == 'timoshenko'
        EI, GA = p.EIy, p.GAy
        phi = 12.0 * EI / (GA * h ** 2) if timo else np.zeros_like(h)
        N, dN, Mr, dMr = _bending_shapes(_GAUSS_XI, h[:, None], phi[:, None])
        w = _GAUSS_W[None, :] * h[:, None]
        k = EI[:, None, None] * np.einsum('eq,eqi,eqj->eij', w, dMr, dMr)
        if timo:
            gv = (phi / ((1 + phi) * h))[:, None] * np.stack(
                [-np.ones_like(h), -0.5 * h, np.ones_like(h), -0.5 * h], axis=1)
            k = k + (GA * h)[:, None, None] * gv[:, :, None] * gv[:, None, :]
        m = p.mass[:, None, None] * np.einsum('eq,eqi,eqj->eij', w, N, N)
        if timo:
            m = m + p.rot_y[:, None, None] * np.einsum('eq,eqi,eqj->eij', w, Mr, Mr)
        s = np.array([1.0, -1.0, 1.0, -1.0])
        ss = np.outer(s, s)
        k, m = k * ss, m * ss
        nb = 2 * self.n
        K = np.zeros((nb, nb))
        M = np.zeros((nb, nb))
        for e in range(len(h)):
            sl = slice(2 * e, 2 * e + 4)
            K[sl, sl] += k[e]
            M[sl, sl] += m[e]
        Ka = np.zeros((self.n, self.n))
        Ma = np.zeros((self.n, self.n))
        for e in range(len(h)):
            sl = slice(e, e + 2)
            Ka[sl, sl] += p.EA[e] / h[e] * np.array([[1, -1], [-1, 1]])
            Ma[sl, sl] += p.mass[e] * h[e] / 6 * np.array([[2, 1], [1, 2]])
        for nd, mk in zip(d.lump_node, d.lump_mass):
            M[2 * nd, 2 * nd] += mk
            Ma[nd, nd] += mk
        K, M = 0.5 * (K + K.T), 0.5 * (M + M.T)
        return K, M, Ka, Ma

    def surface_bz(self, d: Design, case: str):
        c = self.cases[case]
        f = interpolate(self.nodes, c['xq'], self.model, d.props)
        w = f['w'][:, self.gz]
        ry = f['ry'][:, self.gz]
        pn = c['panels']
        return w * pn.nr[:, None] + (pn.rc * pn.nx)[:, None] * ry, w

    # -------------------------------------------------------------- evaluation
    @staticmethod
    def _freqs(K, B, n_rigid, n_keep):
        lam, vec = sla.eigh(K, B, subset_by_index=[0, n_rigid + n_keep - 1])
        lam, vec = lam[n_rigid:], vec[:, n_rigid:]
        return np.sqrt(np.maximum(lam, 0)) / (2 * np.pi), vec

    def evaluate(self, z, *, cases=('A', 'B_none'), plateau=True):
        d = make_design(z, self)
        K, M, Ka, Ma = self.beam_matrices(d)
        out = {'design': d}
        fb, vb = self._freqs(K, M, 2, 3)
        fa, _ = self._freqs(Ka, Ma, 1, 1)
        out['dry'] = dict(bend=fb, axial=fa[0], vec=vb)
        for case in cases:
            c = self.cases[case]
            bz, wz = self.surface_bz(d, case)
            Az = bz.T @ c['G1'] @ bz
            Az = 0.5 * (Az + Az.T)
            fbw, vbw = self._freqs(K, M + Az, 2, 3)
            faw, _ = self._freqs(Ka, Ma + c['Au'], 1, 1)
            res = dict(bend=fbw, axial=faw[0], vec=vbw, Az=Az)
            if case == 'A' and plateau:
                res['plateau'] = [self.plateau(case, bz, wz, vbw[:, k]) for k in range(2)]
            out[case] = res
        return out

    def plateau(self, case, bz, wz, q, lo=0.20, hi=0.79):
        c = self.cases[case]
        pn = c['panels']
        phi = c['P1'] @ (bz @ q)
        w = wz @ q
        dx = np.abs(pn.x2 - pn.x1)
        num = -RHO * np.pi * phi * pn.nr * pn.rc * pn.ds * w
        den = RHO * np.pi * pn.rc ** 2 * w ** 2 * dx
        sel = (pn.xc >= lo * L) & (pn.xc <= hi * L)
        return float(num[sel].sum() / den[sel].sum())


def achieved(out) -> dict:
    dry, A, B = out['dry'], out['A'], out['B_none']
    a = {
        'f_dry_bend1': dry['bend'][0], 'f_dry_bend2': dry['bend'][1],
        'f_dry_bend3': dry['bend'][2], 'f_dry_axial1': dry['axial'],
    }
    for tag, c in (('A', A), ('B', B)):
        for k in range(3):
            a[f'{tag}_ratio_bend{k + 1}'] = c['bend'][k] / dry['bend'][k]
        a[f'{tag}_ratio_axial1'] = c['axial'] / dry['axial']
    if 'plateau' in A:
        a['A_plateau_bend1'], a['A_plateau_bend2'] = A['plateau']
    return a


def residuals(out) -> dict:
    a = achieved(out)
    r = {}
    for k, (t, tol, kind) in TARGETS.items():
        if k not in a:
            continue
        r[k] = (a[k] / t - 1.0) / tol if kind == 'rel' else (a[k] - t) / tol
    d = out['design']
    dry, A = out['dry'], out['A']
    # order switch: dry b1 < a1 < b2; wet A b1 < b2 < a1 (2 % margin, hinge)
    margin = 0.02
    r['order_dry_a1>b1'] = max(0.0, 1 + margin - dry['axial'] / dry['bend'][0]) / margin
    r['order_dry_b2>a1'] = max(0.0, 1 + margin - dry['bend'][1] / dry['axial']) / margin
    r['order_wetA_a1>b2'] = max(0.0, 1 + margin - A['axial'] / A['bend'][1]) / margin
    r['station_cap'] = max(0.0, d.station_mass.max() - M_STATION_MAX) / 0.5
    r['back_half'] = max(0.0, 0.55 - d.back_fraction) / 0.02
    r['feasible'] = 0.0 if d.feasible else 100.0
    r['shell_fits'] = max(0.0, d.shell_deficit) / 2.0
    r['density'] = max(0.0, d.station_density.max() / RHO_EQ_MAX - 1.0) / 0.02
    return r


def objective(z, ev):
    try:
        out = ev.evaluate(z)
    except (ValueError, np.linalg.LinAlgError):
        return 1e6
    r = residuals(out)
    if not HINGE['on']:
        return float(sum(WEIGHTS.get(k, 1.0) * v * v for k, v in r.items()))
    f = 0.0
    for k, v in r.items():
        if k in FAR:
            f += HINGE['far_w'] * v * v
        elif k in TARGETS:
            f += 0.2 * v * v + HINGE['w'] * max(0.0, abs(v) - HINGE['at']) ** 2
        else:
            f += v * v
    return float(f)


_EV = {}


def _obj_global(z, model):
    if model not in _EV:
        _EV[model] = Evaluator(model)
    return objective(z, _EV[model])


def _bounds():
    return BOUNDS_STA if INTERP['mode'] == 'stations' else BOUNDS


def _names():
    return NAMES_STA if INTERP['mode'] == 'stations' else NAMES


def search(model: str, *, seed: int, maxiter: int, popsize: int, workers: int):
    BOUNDS = _bounds()
    ev = _EV.setdefault(model, Evaluator(model))
    t0 = time.perf_counter()
    res = differential_evolution(_obj_global, BOUNDS, args=(model,), seed=seed, maxiter=maxiter,
                                 popsize=popsize, tol=1e-8, mutation=(0.5, 1.0),
                                 recombination=0.8, polish=False, workers=workers,
                                 updating='deferred' if workers != 1 else 'immediate',
                                 init='sobol')
    z = res.x
    pol = minimize(objective, z, args=(ev,), method='Nelder-Mead',
                   bounds=BOUNDS, options=dict(maxfev=3000, xatol=1e-4, fatol=1e-6))
    if pol.fun < res.fun:
        z = pol.x
    return z, objective(z, ev), time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--quick', action='store_true', help='small search (smoke test)')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--models', default='timoshenko')
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--write', action='store_true', help='write config/paper_body.yaml')
    ap.add_argument('--plateau-weight', type=float, default=0.2,
                    help='weight of the two C_a(x) plateau residuals (default 1)')
    ap.add_argument('--maxiter', type=int, default=120)
    ap.add_argument('--start', default=','.join(str(v) for v in Z_FINAL),
                    help='design vector to polish (default: the stored result)')
    ap.add_argument('--search', action='store_true',
                    help='global differential-evolution search instead of polishing --start '
                         '(about 15 CPU-minutes per model)')
    ap.add_argument('--popsize', type=int, default=10)
    ap.add_argument('--interpretation', choices=('strips', 'stations'), default=None,
                    help="station-mass reading (default: the stored result's)")
    ap.add_argument('--kappa', type=float, default=None,
                    help='shear coefficient (default: the stored '
                    'result\'s; Cowper = "none")')
    ap.add_argument('--first-pass-objective', action='store_true',
                    help='plain weighted least squares of the first pass (no hinge)')
    args = ap.parse_args(argv)
    HINGE['on'] = not args.first_pass_objective
    INTERP['mode'] = args.interpretation or STORED['interpretation']
    global KAPPA
    KAPPA = args.kappa if args.kappa is not None else STORED['kappa']
    if args.interpretation and args.interpretation != STORED['interpretation'] \
            and not args.search and args.start == ','.join(str(v) for v in Z_FINAL):
        ap.error('--interpretation differs from the stored result: give --start or --search')
    BOUNDS = _bounds()
    WEIGHTS['A_plateau_bend1'] = WEIGHTS['A_plateau_bend2'] = args.plateau_weight
    maxiter, popsize = (30, 8) if args.quick else (args.maxiter, args.popsize)
    best = None
    for model in args.models.split(','):
        if not args.search:
            ev = _EV.setdefault(model, Evaluator(model))
            z0 = np.array([float(v) for v in args.start.split(',')])
            t0 = time.perf_counter()
            pol = minimize(objective, z0, args=(ev,), method='Nelder-Mead', bounds=BOUNDS,
                           options=dict(maxfev=args.maxiter * 10, xatol=1e-4, fatol=1e-6,
                                        adaptive=True))
            z, f, dt = pol.x, pol.fun, time.perf_counter() - t0
        else:
            z, f, dt = search(model, seed=args.seed, maxiter=maxiter, popsize=popsize,
                              workers=args.workers)
        print(f'[{model}] objective {f:.4f} ({dt:.0f} s)')
        print(report_design(model, z))
        print('  z = ' + repr([round(float(v), 6) for v in z]))
        if best is None or f < best[1]:
            best = (model, f, z)
    print(f'best model: {best[0]}, objective {best[1]:.4f}')
    if args.write:
        out = ROOT / 'config' / 'paper_body.yaml'
        out.write_text(structure_yaml(best[0], best[2]))
        print(f'wrote {out}')
    return best


def report_design(model, z):
    ev = _EV.setdefault(model, Evaluator(model))
    out = ev.evaluate(z, cases=('A', 'B_none', 'B_phi_zero'))
    d = out['design']
    a = achieved(out)
    lines = ['  parameters: ' + ', '.join(f'{n}={v:.4g}' for n, v in zip(_names(), z))]
    lines.append(f'  shell mass {d.m_shell:.1f} kg, total {d.total:.2f} kg, max station '
                 f'{d.station_mass.max():.2f} kg at x={d.station_x[np.argmax(d.station_mass)]:.2f}'
                 f', back-half fraction {d.back_fraction:.3f}, max 0.1 m section density '
                 f'{d.station_density.max():.0f} kg/m3, interpretation {d.interpretation}, '
                 f'kappa {KAPPA or "Cowper"}')
    lines.append('  lumped: ' + ', '.join(f'{m:.1f} kg @ {x:.2f} m'
                                          for x, m in zip(d.lump_x, d.lump_mass)))
    for k, (t, tol, kind) in TARGETS.items():
        v = a[k]
        ok = abs(v / t - 1) <= tol if kind == 'rel' else abs(v - t) <= tol
        tol_txt = tol if kind == 'abs' else f'{tol:.0%}'
        lines.append(f'  {k:<17} {v:8.3f}  paper {t:7.3f} ± {tol_txt}'
                     f'  {"pass" if ok else "FAIL"}')
    P = out['B_phi_zero']
    lines.append('  B phi_zero ratios: ' + ', '.join(
        f'{P["bend"][k] / out["dry"]["bend"][k]:.3f}' for k in range(3))
        + f', axial {P["axial"] / out["dry"]["axial"]:.3f}')
    A = out['A']
    lines.append(f'  wet A: bend {np.round(A["bend"], 1)}, axial {A["axial"]:.1f}; dry: bend '
                 f'{np.round(out["dry"]["bend"], 1)}, axial {out["dry"]["axial"]:.1f}')
    return '\n'.join(lines)


def structure_yaml(model: str, z, *, elements: int = 66, panels: int = 320,
                   comments: bool = True) -> str:
    """Return the body YAML of a design (geometry fixed, structure from the design)."""
    ev = _EV.setdefault(model, Evaluator(model))
    d = make_design(z, ev)
    t_tab = ', '.join(f'[{x:.4g}, {t:.6f}]' for x, t in zip(T_STATIONS, d.t_nodes))
    m_tab = ', '.join(f'[{x:.4g}, {m:.4f}]' for x, m in zip(d.m_x, d.m_nodes))
    lumps = sorted((x, m) for x, m in zip(d.lump_x, d.lump_mass) if m > 0.05)
    lump_txt = '\n'.join(f'    - {{x_m: {x:.2f}, mass_kg: {m:.4f}}}' for x, m in lumps)
    c = (lambda txt: txt) if comments else (lambda txt: '')
    sta = d.interpretation == 'stations'
    if sta:
        reading = ('FE stations -- a light shell plus ' + str(len(lumps)) + ' lumped station '
                   'masses at x = 0, 0.1, ..., 3.3 m (every 2nd beam node); station = lump + '
                   'shell of its +-0.05 m, <= 54.7 kg')
    else:
        reading = '0.1 m strips of the distributed mass (33 strips), <= 54.7 kg each'
    head = c("# The seed paper's example body (§3), reconstructed by "
             'scripts/calibrate_paper_body.py\n'
             '# (second pass); see doc/paper_body.md for the reasoning and the achieved '
             'numbers.\n'
             '# Given by the paper: R = 0.25 m, L = 3.3 m, 0.2 m cone nose, flat tail, '
             'rho = 1000 kg/m3,\n'
             '# E = 9.8e9 Pa (the paper\'s "EI = 9.8e9 N/m2" read as Young\'s modulus), '
             'nu = 0.3,\n'
             '# total structural mass 612.5 kg (Table 2), station masses <= 54.7 kg (Fig. 5), '
             'mostly aft.\n'
             '# Reconstructed (not in the paper): wall thickness t(x), the mass distribution, '
             'beam model.\n'
             f'# Station-mass reading used here: {reading}.\n')
    text = head + GEOMETRY_YAML
    text += 'structure:\n'
    text += c(f'  # {model}: a thin shell with L/D = 6.6 has strong shear deformation and rotary\n'
              "  # inertia in its higher bending modes; that is what compresses the paper's dry\n"
              '  # f2/f1 = 2.18 and f3/f1 = 3.21 (Euler-Bernoulli free-free: 2.76 and 5.40).\n')
    text += f'  model: {model}\n  youngs_modulus_pa: 9.8e9\n  poisson_ratio: 0.3\n'
    if KAPPA is not None:
        text += c('  # shear coefficient set explicitly (see doc/paper_body.md)\n')
        text += f'  shear_coefficient: {KAPPA:g}\n'
    cowper = 'Cowper thin-ring shear coefficient (package default). ' if KAPPA is None else ''
    text += c('  # shell wall, linear between tail, mid-body and nose stations (x from the '
              'tail, m);\n'
              f'  # {cowper}Shell own mass at 1600 kg/m3\n'
              '  # (chopped-glass GRP, consistent with E ~ 10 GPa): '
              f'{d.m_shell:.1f} kg of the total.\n')
    text += f'  wall_thickness_m: [{t_tab}]\n'
    if sta:
        text += c("  # distributed mass = the shell's own mass only (tabulated, linear between "
                  'points; it\n'
                  '  # carries its rotary inertia on the wall radius, which is exact for a '
                  'shell).\n')
    else:
        text += c('  # distributed mass (shell + frames + distributed equipment), kg/m, linear '
                  'between\n'
                  '  # stations; it carries its rotary inertia on the wall radius (package '
                  'convention).\n')
    text += f'  mass_per_length_kg_m: [{m_tab}]\n'
    if lump_txt:
        if sta:
            text += c('  # station masses (frames + equipment) as point masses on beam nodes (no '
                      'own rotary\n'
                      '  # inertia); each plus the shell of its +-0.05 m is <= 54.7 kg.\n')
        else:
            text += c('  # equipment units as point masses (no own rotary inertia), each under '
                      'the 54.7 kg\n'
                      '  # station cap together with the distributed mass of its 0.1 m strip.\n')
        text += '  lumped_masses:\n' + lump_txt + '\n'
    x_heavy = d.station_x[np.argmax(d.station_mass)]
    text += c(f'# total {d.total:.2f} kg; heaviest station {d.station_mass.max():.2f} kg at\n'
              f'# x = {x_heavy:.2f} m; back half (x < 1.65 m) carries '
              f'{100 * d.back_fraction:.1f} % of the mass;\n'
              f'# densest 0.1 m section {d.station_density.max():.0f} kg/m3 '
              f'(limit {RHO_EQ_MAX:.0f}).\n'
              '# Case A = this file; Case B = --wetted-fraction 0.5 --free-surface none (the '
              "paper's\n"
              '# assumption; phi_zero is reported too).\n')
    text += 'immersion: {wetted_fraction: 1.0, free_surface: none}\n'
    text += c('# converged: see doc/paper_body.md (elements 66 -> 132 and panels 320 -> 640 '
              'change the\n'
              '# frequencies by < 0.1 % and the added mass by < 0.2 %).\n')
    text += f'mesh: {{elements: {elements}, panels: {panels}}}\n'
    return text


def verify(model: str, z, *, elements: int = 66, panels: int = 320):
    """Run the package's own pipeline on the YAML of a design (all three cases)."""
    from hydroelastic_ros.core.modal.wet_modes import solve_modes
    from hydroelastic_ros.io.files.build import beam_model, fluid_problem
    body = parse_body(structure_yaml(model, z, elements=elements, panels=panels))
    out = {}
    for case, frac, fs in (('A', 1.0, 'none'), ('B_none', 0.5, 'none'),
                           ('B_phi_zero', 0.5, 'phi_zero')):
        b = body.with_immersion(wetted_fraction=frac, free_surface=fs)
        t0 = time.perf_counter()
        res = solve_modes(beam_model(b), fluid_problem(b), n_panels=panels)
        out[case] = (res, time.perf_counter() - t0)
    return body, out


if __name__ == '__main__':
    main()

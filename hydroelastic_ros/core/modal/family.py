"""
A family of added-mass matrices over the wetted fraction, in one fixed coordinate set.

The body crosses the free surface along its axis, tail wetted (the paper's Case B is one
snapshot of that crossing; doc/design.md §3 and §4.3). For every wetted fraction s the
added mass A(s) on the beam DOFs comes from the BEM exactly as for a single basis
(:func:`~.added_mass.beam_added_mass`, same panels, same origin). It is then expressed in
generalized coordinates that do not depend on s,

    u = Φ q,    Φ = [T, Φ_d],

T the six rigid shapes about the structural centre of mass (surge, sway, heave, roll, pitch,
yaw) and Φ_d the first ``n_coordinate_modes`` dry elastic modes of every kind, each
M-normalised (φᵀMφ = 1). Then

    K_q = ΦᵀKΦ,   M_q = ΦᵀMΦ,   A_q(s) = ΦᵀA(s)Φ

(K_q = diag(0, ω_d²), M_q = diag(M_RB, I) up to round-off). Because Φ is fixed, A_q(s) is
as smooth in s as A(s), and a state q stays meaningful when s changes.

The wet modes at each s solve the reduced free–free problem K_q y = ω² (M_q + A_q(s)) y,
group by group as :func:`~.wet_modes.solve_modes` does on the full FE set: within the
coordinates of one DOF group (its rigid DOFs and its dry modes) the first eigenpairs are the
rigid motions and are dropped; the elastic ones are (M_q + A_q)-orthogonal to them, the
round-off rigid part is projected out, and they are normalised yᵀ(M_q + A_q)y = 1. A wet
mode's full FE shape is Φ y, from which its generalized masses and C_a follow as in the single
basis (:func:`~.wet_modes._generalized`). The truncation of Φ_d is the only difference from
the full FE solve; the tests bound it at the endpoints.

At s = 0 there is no fluid: A = 0 and the wet modes are the dry ones. Their C_a is stored as
0, the coefficient of a zero added mass (as for torsion, which moves no fluid): the ratio
ψᵀAψ / ∫ρπr²ψ² is 0/0 there, and its limit s → 0⁺ is no finite number to store in general
(for a flat tail the axial C_a grows like 1/s, since the end's added mass stays while the
displaced mass vanishes: axial_1 of the paper body has 0.73, 1.2, 2.9, 6.3 at s = 0.1, 0.05,
0.02, 0.01).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .added_mass import beam_added_mass, FluidProblem, plane_dofs
from .beam import assemble, distributed_mass_matrix, mass_properties
from .dofs import RIGID_DOFS, rigid_shapes
from .wet_modes import (_coupled_modes, _generalized, _group_modes, BeamModel, coarse_panels,
                        COUPLED, displaced_line_density, dominant_kind, elastic_eigen, KINDS,
                        Mode, RIGID_OF)

#: Default number of dry elastic modes of each kind kept as coordinates.
DEFAULT_COORDINATE_MODES = 30
#: Default number of wet modes of each kind reported per fraction.
DEFAULT_WET_MODES = 10


@dataclass
class FamilyResult:
    """Everything the family file and its report need (body frame, origin at the cg)."""

    fractions: np.ndarray              # (n_s,) wetted fractions, increasing
    free_surface: str
    nodes_x: np.ndarray                # (n,) body frame
    x_origin: float                    # body-file x of the origin
    model: str
    props: object
    K: np.ndarray                      # (6n, 6n)
    M: np.ndarray                      # (6n, 6n)
    coordinates: np.ndarray            # Φ, (6n, n_q)
    coordinate_kind: list[str]         # 'rigid' or the dry mode's kind
    coordinate_names: list[str]
    dry: list[Mode]                    # the dry modes of Φ_d, in column order
    stiffness_q: np.ndarray            # (n_q, n_q)
    mass_q: np.ndarray                 # (n_q, n_q)
    added_mass_q: np.ndarray           # (n_s, n_q, n_q)
    rigid_added_mass: np.ndarray       # (n_s, 6, 6) about the origin, from the rigid BEM rhs
    wet_names: list[str]
    wet_kind: list[str]
    wet_freq_hz: np.ndarray            # (n_s, k)
    wet_ca: np.ndarray                 # (n_s, k), 0 at s = 0 (no added mass)
    wet_added_mass: np.ndarray         # (n_s, k) displacement-normalised ψᵀAψ (kg)
    wet_shapes_q: np.ndarray           # (n_s, n_q, k), yᵀ(M_q + A_q)y = 1
    wetted_volume: np.ndarray          # (n_s,) m³
    centre_of_buoyancy_x: np.ndarray   # (n_s,) body frame
    line_density: np.ndarray           # (n_s, n - 1) wetted ρπr² per element (kg/m)
    convergence: np.ndarray            # (n_s,) N vs N/2 panels change of the rigid diagonal
    asymmetry: np.ndarray              # (n_s,) raw BEM asymmetry
    n_panels: int
    mass: float
    inertia: np.ndarray
    rho: float
    centre_of_gravity: np.ndarray = field(default_factory=lambda: np.zeros(3))


def _convergence(fine: np.ndarray, coarse: np.ndarray) -> float:
    d1, d0 = np.diag(fine), np.diag(coarse)
    sel = np.abs(d1) > 1e-9 * np.abs(d1).max()
    return float(np.max(np.abs(d1[sel] - d0[sel]) / np.abs(d1[sel])))


def _dry_coordinates(K, M, T, nodes, n_coord, eccentric):
    """Return the dry elastic modes kept as coordinates (M-normalised, as solve_modes groups)."""
    groups = plane_dofs(len(nodes))
    zero = np.zeros_like(M)
    dry = []
    for kinds in (COUPLED if eccentric else [(k,) for k in KINDS]):
        if len(kinds) == 1:
            kind = kinds[0]
            dry.extend(_group_modes(K, M, groups[kind], T[:, list(RIGID_OF[kind])], kind,
                                    n_coord, Mgen=M, A=zero, Md=zero))
        else:
            d, _ = _coupled_modes(K, M, groups, kinds, T, n_coord, Mgen=M, A=zero, Md=zero)
            dry.extend(d)
    return dry


def _reduced_modes(Kq, Bq, cols_rigid, cols, kinds, Phi, B, groups, n_keep):
    """Wet modes of one group in the reduced coordinates (see the module docstring)."""
    idx = np.concatenate([cols_rigid, cols]).astype(int)
    nr = len(cols_rigid)
    Kg, Bg = Kq[np.ix_(idx, idx)], Bq[np.ix_(idx, idx)]
    lam, vec = elastic_eigen(Kg, Bg, np.eye(len(idx))[:, :nr])
    counts = {k: 0 for k in kinds}
    out = []
    for j in range(vec.shape[1]):
        y = np.zeros(Kq.shape[0])
        y[idx] = vec[:, j]
        if len(kinds) == 1:
            kind = kinds[0]
        else:
            kind = dominant_kind(Phi @ y, B, groups, kinds)
        if counts[kind] >= n_keep:
            continue
        counts[kind] += 1
        big = np.argmax(np.abs(y[6:])) + 6          # sign: largest elastic coordinate > 0
        if y[big] < 0:
            y = -y
        out.append((kind, counts[kind], float(np.sqrt(max(lam[j], 0.0)) / (2 * np.pi)), y))
        if all(c >= n_keep for c in counts.values()):
            break
    return out


def solve_family(beam: BeamModel, problems: list[FluidProblem | None], fractions, *,
                 n_panels: int, free_surface: str, rho: float,
                 n_coordinate_modes: int = DEFAULT_COORDINATE_MODES,
                 n_keep: int = DEFAULT_WET_MODES, progress=None) -> FamilyResult:
    """
    Added-mass family and wet modes of ``beam`` over ``fractions`` (module docstring).

    Parameters
    ----------
    beam : BeamModel
        The structure (assembled once).
    problems : list of FluidProblem or None
        The fluid problem at each fraction; None for a dry fraction (s = 0).
    fractions : array_like
        The wetted fractions, strictly increasing in [0, 1].
    n_panels : int
        Panels on the wetted meridian at every fraction, as a single basis uses.
    free_surface, rho
        Recorded in the result (the problems carry them).
    n_coordinate_modes : int
        Dry elastic modes of each kind kept as coordinates (at most the FE count).
    n_keep : int
        Wet modes of each kind reported per fraction, at most ``n_coordinate_modes``.
    progress : callable, optional
        Called with one progress line per stage.

    """
    say = progress or (lambda msg: None)
    s = np.asarray(fractions, dtype=float)
    if len(problems) != s.size:
        raise ValueError('solve_family: one problem per fraction')
    if n_keep > n_coordinate_modes:
        raise ValueError(f'wet modes per kind ({n_keep}) exceed the coordinate modes '
                         f'({n_coordinate_modes})')
    say('assembling beam, dry coordinate modes')
    K, M = assemble(beam.nodes_x, beam.props, beam.model, beam.lumped)
    T0 = rigid_shapes(beam.nodes_x, 0.0)
    m_tot = float((T0.T @ M @ T0)[0, 0])
    x_cg = float((T0.T @ M @ T0)[2, 4] / -m_tot)
    nodes = beam.nodes_x - x_cg
    T = rigid_shapes(nodes, 0.0)
    eccentric = any(lm.z != 0.0 for lm in beam.lumped)
    dry = _dry_coordinates(K, M, T, nodes, n_coordinate_modes, eccentric)
    Phi = np.column_stack([T] + [m.shape for m in dry])
    nq = Phi.shape[1]
    sym = (lambda a: 0.5 * (a + a.T))
    Kq, Mq = sym(Phi.T @ K @ Phi), sym(Phi.T @ M @ Phi)
    coord_kind = ['rigid'] * 6 + [m.kind for m in dry]
    coord_names = [f'rigid_{d}' for d in RIGID_DOFS] + [m.name for m in dry]
    groups = plane_dofs(len(nodes))
    group_sets = COUPLED if eccentric else [(k,) for k in KINDS]
    n_e = nodes.size - 1
    ns = s.size
    Aq = np.zeros((ns, nq, nq))
    rigid = np.zeros((ns, 6, 6))
    vol, cbx = np.zeros(ns), np.zeros(ns)
    line = np.zeros((ns, n_e))
    conv, asym = np.zeros(ns), np.zeros(ns)
    rows = []
    for i, (si, prob) in enumerate(zip(s, problems)):
        if prob is None:
            A = np.zeros_like(M)
            Md = np.zeros_like(M)
            cbx[i] = beam.nodes_x[0] - x_cg       # the limit of an empty wetted part: the tail
        else:
            say(f'fraction {si:g}: {n_panels} and {coarse_panels(prob, n_panels)} panels')
            added = beam_added_mass(prob, beam.nodes_x, beam.model, beam.props,
                                    n_panels=n_panels, origin_x=x_cg)
            coarse = beam_added_mass(prob, beam.nodes_x, beam.model, beam.props,
                                     n_panels=coarse_panels(prob, n_panels), origin_x=x_cg)
            A = added.beam
            rigid[i] = added.rigid
            conv[i] = _convergence(added.rigid, coarse.rigid)
            asym[i] = added.asymmetry
            line[i] = displaced_line_density(prob, beam.nodes_x)
            Md = distributed_mass_matrix(nodes, line[i])
            vol[i] = prob.wetted_volume
            cbx[i] = prob.wetted_centroid_x - x_cg
        Aq[i] = sym(Phi.T @ A @ Phi)
        Bq = Mq + Aq[i]
        B = M + A
        modes = []
        for kinds in group_sets:
            cr = [j for k in kinds for j in RIGID_OF[k]]
            cols = [6 + j for j, m in enumerate(dry) if m.kind in kinds]
            modes.extend(_reduced_modes(Kq, Bq, cr, cols, kinds, Phi, B, groups, n_keep))
        per = []
        modes.sort(key=lambda m: (KINDS.index(m[0]), m[1]))   # kind, then number: fixed order
        for kind, number, f_hz, y in modes:
            m = Mode(kind=kind, number=number, freq_hz=f_hz, shape=Phi @ y)
            _generalized(m, M, A, Md)
            per.append((m, y))
        rows.append(per)
    names = [m.name for m, _ in rows[0]]
    for i, per in enumerate(rows):
        if [m.name for m, _ in per] != names:
            raise ValueError(f'fraction {s[i]:g}: the wet modes differ in kind from s = '
                             f'{s[0]:g} (an off-axis mass swaps their classification)')
    k = len(names)
    f_hz = np.array([[m.freq_hz for m, _ in per] for per in rows])
    ca = np.array([[0.0 if prob is None else (np.nan if m.ca is None else m.ca)
                    for m, _ in per] for per, prob in zip(rows, problems)])
    gadd = np.array([[m.gen_added_mass for m, _ in per] for per in rows])
    shapes = np.stack([np.column_stack([y for _, y in per]) for per in rows]) if k else \
        np.zeros((ns, nq, 0))
    inertia, r_g = (T.T @ M @ T)[3:, 3:].copy(), np.zeros(3)
    if eccentric:
        _, r_g, inertia = mass_properties(M, nodes, 0.0)
        r_g[0] = 0.0
    return FamilyResult(
        fractions=s, free_surface=free_surface, nodes_x=nodes, x_origin=x_cg, model=beam.model,
        props=beam.props, K=K, M=M, coordinates=Phi, coordinate_kind=coord_kind,
        coordinate_names=coord_names, dry=dry, stiffness_q=Kq, mass_q=Mq, added_mass_q=Aq,
        rigid_added_mass=rigid, wet_names=names, wet_kind=[m.kind for m, _ in rows[0]],
        wet_freq_hz=f_hz, wet_ca=ca, wet_added_mass=gadd, wet_shapes_q=shapes,
        wetted_volume=vol, centre_of_buoyancy_x=cbx, line_density=line,
        convergence=conv, asymmetry=asym, n_panels=n_panels, mass=m_tot, inertia=inertia,
        rho=rho, centre_of_gravity=r_g)

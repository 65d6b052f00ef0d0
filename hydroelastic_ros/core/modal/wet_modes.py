"""
Dry and wet natural modes of a free–free beam with fluid added mass (doc/design.md §3).

K φ = ω² (M + A) φ, dry with A = 0. The beam on its axis with an axisymmetric fluid is
uncoupled between four DOF groups — bending in x–z (w, ry), bending in x–y (v, rz), axial
(u) and torsion (rx) — so each group is solved on its own: the classification is exact and
the degenerate pair of bending planes never mixes.

A mass off the axis (a ballast, :class:`~.beam.LumpedMass` ``z``) couples axial motion with
bending in x–z (u–ry) and torsion with bending in x–y (v–rx). Then, and only then, those
groups are solved together — (bending_z, axial) with the rigid heave, pitch and surge,
(bending_y, torsion) with sway, yaw and roll — and each mode is classified by the sub-group
that carries the larger part of its kinetic energy ψᵀBψ; the rest is unchanged.

Rigid modes are the rigid shapes of each group (heave/pitch, sway/yaw, surge, roll). The
elastic modes of the generalized symmetric eigenproblem are (M + A)-orthogonal to them; we
project any round-off component out and normalise φᵀ(M + A)φ = 1 (wet) or φᵀMφ = 1 (dry).
Each wet mode is paired with a dry mode of its group by the mass-weighted MAC.

Per mode we report, with the shape scaled to unit maximum displacement (the paper's
displacement normalisation, Table 2): the generalized dry mass φᵀMφ, wet mass φᵀ(M+A)φ,
added mass φᵀAφ and C_a = φᵀAφ / ∫ρπr²w² dx (for axial, ∫ρπr²u² dx). The paper's eq. (18)–(19)
reduce to this for the rigid translations.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from .added_mass import AddedMass, beam_added_mass, FluidProblem, plane_dofs
from .beam import assemble, BeamProperties, distributed_mass_matrix, LumpedMass, mass_properties
from .bem import ASSEMBLY_BYTES_PER_PAIR
from .dofs import NDOF_NODE, rigid_shapes

KINDS = ('bending_z', 'bending_y', 'axial', 'torsion')
SHORT = {'bending_z': 'bend_z', 'bending_y': 'bend_y', 'axial': 'axial', 'torsion': 'torsion'}
# rigid DOFs (columns of dofs.rigid_shapes) belonging to each group
RIGID_OF = {'bending_z': (2, 4), 'bending_y': (1, 5), 'axial': (0,), 'torsion': (3,)}
# groups an off-axis mass couples (u–ry and v–rx), solved together when it is present
COUPLED = (('bending_z', 'axial'), ('bending_y', 'torsion'))


@dataclass(frozen=True)
class BeamModel:
    """Structural inputs: nodes in body-file x, per-element properties, lumped masses."""

    nodes_x: np.ndarray
    props: BeamProperties
    model: str = 'euler'
    lumped: tuple[LumpedMass, ...] = ()


@dataclass
class Mode:
    """One natural mode (dry or wet) of one DOF group."""

    kind: str
    number: int
    freq_hz: float
    shape: np.ndarray             # full 6n vector, mass-normalised
    gen_mass: float = 0.0         # displacement-normalised generalized mass (kg)
    gen_added_mass: float = 0.0
    ca: float | None = None

    @property
    def name(self) -> str:
        return f'{SHORT[self.kind]}_{self.number}'


@dataclass
class ModalResult:
    """Everything the CLI, the report and the basis file need."""

    nodes_x: np.ndarray           # body frame (origin at the structural cg)
    x_origin: float               # body-file x of the body-frame origin
    model: str
    props: BeamProperties
    K: np.ndarray
    M: np.ndarray
    added: AddedMass
    added_coarse: AddedMass
    dry: list[Mode]
    wet: list[Mode]
    pairs: list[tuple[int, int, float]]    # (wet index, dry index, MAC)
    mass: float
    inertia: np.ndarray           # 3×3 about the cg
    displaced_line_density: np.ndarray     # per element, wetted ρπr² (kg/m)
    ca_distribution: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    centre_of_gravity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # from origin

    @property
    def added_mass_convergence(self) -> float:
        """
        Relative change of the rigid added-mass diagonal between N/2 and N panels.

        The Richardson estimate (O(1/N)) differs from the N-panel value by this amount.
        """
        d1, d0 = np.diag(self.added.rigid), np.diag(self.added_coarse.rigid)
        sel = np.abs(d1) > 1e-9 * np.abs(d1).max()
        return float(np.max(np.abs(d1[sel] - d0[sel]) / np.abs(d1[sel])))


def _group_modes(K, B, idx, rig, kind, n_keep, *, Mgen, A, Md):
    """Elastic modes of one DOF group, mass-normalised to B, rigid part projected out."""
    Kg, Bg = K[np.ix_(idx, idx)], B[np.ix_(idx, idx)]
    lam, vec = sla.eigh(Kg, Bg)
    R = rig[idx]
    n_rigid = R.shape[1]
    lam, vec = lam[n_rigid:], vec[:, n_rigid:]
    # remove any rigid component (round-off), then B-normalise
    G = R.T @ Bg @ R
    vec = vec - R @ np.linalg.solve(G, R.T @ Bg @ vec)
    vec = vec / np.sqrt(np.einsum('ij,ij->j', vec, Bg @ vec))
    modes = []
    for k in range(min(n_keep, vec.shape[1])):
        full = np.zeros(K.shape[0])
        full[idx] = vec[:, k]
        modes.append(Mode(kind=kind, number=k + 1, freq_hz=float(np.sqrt(max(lam[k], 0.0))
                                                                 / (2 * np.pi)), shape=full))
    for m in modes:
        _generalized(m, Mgen, A, Md)
    return modes


def dominant_kind(full: np.ndarray, B: np.ndarray, groups, kinds) -> str:
    """Return the kind whose DOF group carries the largest share of the mode's B-norm."""
    share = [float(full[groups[k]] @ B[np.ix_(groups[k], groups[k])] @ full[groups[k]])
             for k in kinds]
    return kinds[int(np.argmax(share))]


def elastic_eigen(Kg: np.ndarray, Bg: np.ndarray, R: np.ndarray) -> tuple:
    """
    Elastic eigenpairs of K y = λ B y on a free body with rigid shapes R (columns).

    The first ``R.shape[1]`` pairs (the rigid motions) are dropped, the round-off rigid part
    of the rest is projected out B-orthogonally and each is normalised to yᵀ B y = 1.
    """
    lam, vec = sla.eigh(Kg, Bg)
    lam, vec = lam[R.shape[1]:], vec[:, R.shape[1]:]
    G = R.T @ Bg @ R
    vec = vec - R @ np.linalg.solve(G, R.T @ Bg @ vec)
    return lam, vec / np.sqrt(np.einsum('ij,ij->j', vec, Bg @ vec))


def _coupled_modes(K, B, groups, kinds, T, n_keep, *, Mgen, A, Md):
    """
    Elastic modes of DOF groups coupled by off-axis masses, classified by kinetic energy.

    The union of ``kinds``' DOFs is solved as one group with all their rigid shapes; each
    mode goes to the kind whose DOFs carry the larger part of ψᵀBψ, and is numbered within
    it; the first ``n_keep`` of each kind are kept.
    """
    idx = np.concatenate([groups[k] for k in kinds])
    rig = T[:, [j for k in kinds for j in RIGID_OF[k]]]
    Kg, Bg = K[np.ix_(idx, idx)], B[np.ix_(idx, idx)]
    lam, vec = elastic_eigen(Kg, Bg, rig[idx])
    counts = {k: 0 for k in kinds}
    modes = []
    for j in range(vec.shape[1]):
        full = np.zeros(K.shape[0])
        full[idx] = vec[:, j]
        kind = dominant_kind(full, B, groups, kinds)
        if counts[kind] >= n_keep:
            continue
        counts[kind] += 1
        modes.append(Mode(kind=kind, number=counts[kind],
                          freq_hz=float(np.sqrt(max(lam[j], 0.0)) / (2 * np.pi)), shape=full))
        if all(c >= n_keep for c in counts.values()):
            break
    for m in modes:
        _generalized(m, Mgen, A, Md)
    return modes, idx


def _disp_component(kind: str) -> int:
    return {'bending_z': 2, 'bending_y': 1, 'axial': 0, 'torsion': 3}[kind]


def _generalized(mode: Mode, M, A, Md):
    """Displacement-normalised generalized masses and C_a of one mode (in place)."""
    c = _disp_component(mode.kind)
    disp = mode.shape[c::NDOF_NODE]
    scale = disp[np.argmax(np.abs(disp))]
    phi = mode.shape / scale
    mode.gen_mass = float(phi @ M @ phi)
    mode.gen_added_mass = float(phi @ A @ phi)
    if mode.kind == 'torsion':
        mode.ca = 0.0
        return
    # ∫ρπr² q² dx with q the displacement field, consistent (exact for the FE field)
    gd = plane_dofs(M.shape[0] // NDOF_NODE)[mode.kind]
    denom = float(phi[gd] @ Md[np.ix_(gd, gd)] @ phi[gd])
    mode.ca = mode.gen_added_mass / denom if denom > 0 else None


def mac_matrix(a: np.ndarray, b: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Mass-weighted modal assurance criterion between the columns of a and b."""
    ab = a.T @ W @ b
    aa = np.einsum('ij,ij->j', a, W @ a)
    bb = np.einsum('ij,ij->j', b, W @ b)
    return ab ** 2 / np.outer(aa, bb)


def displaced_line_density(problem: FluidProblem, nodes_x: np.ndarray) -> np.ndarray:
    """Wetted ρπr² per element (kg/m), by 5-point Gauss on each element."""
    g, wts = np.polynomial.legendre.leggauss(5)
    a, b = nodes_x[:-1], nodes_x[1:]
    xs = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * g[None, :]
    r = problem.meridian.radius(xs.ravel()).reshape(xs.shape)
    wet = np.ones_like(xs) if problem.x_waterline is None else (xs <= problem.x_waterline)
    return problem.rho * np.pi * (r ** 2 * wet) @ (0.5 * wts)


def ca_distribution(problem: FluidProblem, added: AddedMass, mode: Mode, *,
                    n_bins: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """
    Sectional added-mass coefficient C_a(x) of a bending mode (the paper's Fig. 8).

    In each bin along x, C_a = ∫ f w dx / ∫ ρπr² w² dx with f the sectional lateral fluid
    force per unit modal acceleration (from the surface pressure −ρφ, cos γ component):
    the ratio is finite through nodes of w and equals 1 in the strip (2-D) limit.
    Returns bin centres in body-file x and C_a (NaN where the bin carries no motion).
    """
    bem, panels, sm = added.solver, added.panels, added.motion
    n_nodes = mode.shape.size // NDOF_NODE
    gz = plane_dofs(n_nodes)['bending_z']
    shape = mode.shape
    if mode.kind == 'bending_y':     # same surface field by axisymmetry
        gy = plane_dofs(n_nodes)['bending_y']
        shape = np.zeros_like(mode.shape)
        shape[gz] = mode.shape[gy] * np.tile([1.0, -1.0], n_nodes)
    q = shape[gz]
    b = sm.bz @ q
    phi = bem.potentials(1, b[:, None])[:, 0]
    w = sm.w @ q
    dx = np.abs(panels.x2 - panels.x1)
    num = -problem.rho * np.pi * phi * panels.nr * panels.rc * panels.ds * w
    den = problem.rho * np.pi * panels.rc ** 2 * w ** 2 * dx
    edges = np.linspace(panels.xc.min(), panels.xc.max(), n_bins + 1)
    which = np.clip(np.searchsorted(edges, panels.xc, side='right') - 1, 0, n_bins - 1)
    N = np.bincount(which, num, n_bins)
    D = np.bincount(which, den, n_bins)
    ok = D > 1e-6 * D.max()
    ca = np.full(n_bins, np.nan)
    ca[ok] = N[ok] / D[ok]
    return 0.5 * (edges[1:] + edges[:-1]), ca


def coarse_panels(problem: FluidProblem, n_panels: int) -> int:
    """
    Panel count of the coarse solve for the convergence estimate.

    N/2, but at least 16 and at least 2 per segment of the wetted meridian.
    """
    return max(n_panels // 2, 16, 2 * len(problem.wetted.segments))


#: Bytes per dense (6n)×(6n) beam matrix held at once during a solve: K, M, A (fine and
#: coarse), the displaced-mass matrix and the temporaries of the symmetrisation.
_FE_MATRICES = 8


def solve_memory_bytes(n_nodes: int, n_panels: int, *, image: bool = False) -> int:
    """
    Estimate the peak memory of :func:`solve_modes` (bytes).

    The dense BEM assembly of ``n_panels`` panels dominates (measured
    :data:`~.bem.ASSEMBLY_BYTES_PER_PAIR` per panel pair, twice for a free-surface image),
    plus :data:`_FE_MATRICES` dense beam matrices of 6 ``n_nodes`` DOFs.
    """
    bem = ASSEMBLY_BYTES_PER_PAIR * n_panels ** 2 * (2 if image else 1)
    fe = _FE_MATRICES * 8 * (NDOF_NODE * n_nodes) ** 2
    return int(bem + fe)


def solve_modes(beam: BeamModel, problem: FluidProblem, *, n_panels: int, n_keep: int = 10,
                progress=None) -> ModalResult:
    """Dry and wet modes of ``beam`` in ``problem``'s fluid (see module docstring)."""
    say = progress or (lambda msg: None)
    say('assembling beam')
    K, M = assemble(beam.nodes_x, beam.props, beam.model, beam.lumped)
    T0 = rigid_shapes(beam.nodes_x, 0.0)
    m_tot = float((T0.T @ M @ T0)[0, 0])
    # heave–pitch coupling of the rigid shapes about x = 0 is −Σ m x = −m x_cg
    x_cg = float((T0.T @ M @ T0)[2, 4] / -m_tot) if m_tot > 0 else 0.0
    # body frame: origin at the structural cg
    nodes = beam.nodes_x - x_cg
    T = rigid_shapes(nodes, 0.0)
    MRB = T.T @ M @ T
    say(f'fluid: {n_panels} and {n_panels // 2} panels')
    # the fluid problem stays in body-file x; rigid DOFs are about the cg
    added = beam_added_mass(problem, beam.nodes_x, beam.model, beam.props, n_panels=n_panels,
                            origin_x=x_cg)
    coarse = beam_added_mass(problem, beam.nodes_x, beam.model, beam.props,
                             n_panels=coarse_panels(problem, n_panels), origin_x=x_cg)
    A = added.beam
    line = displaced_line_density(problem, beam.nodes_x)
    Md = distributed_mass_matrix(nodes, line)
    say('eigen solutions')
    groups = plane_dofs(len(nodes))
    eccentric = any(lm.z != 0.0 for lm in beam.lumped)
    dry, wet, pairs = [], [], []
    for kinds in (COUPLED if eccentric else [(k,) for k in KINDS]):
        if len(kinds) == 1:
            kind = kinds[0]
            idx = groups[kind]
            rig = T[:, list(RIGID_OF[kind])]
            d = _group_modes(K, M, idx, rig, kind, n_keep, Mgen=M, A=A, Md=Md)
            w = _group_modes(K, M + A, idx, rig, kind, n_keep, Mgen=M, A=A, Md=Md)
        else:
            d, idx = _coupled_modes(K, M, groups, kinds, T, n_keep, Mgen=M, A=A, Md=Md)
            w, _ = _coupled_modes(K, M + A, groups, kinds, T, n_keep, Mgen=M, A=A, Md=Md)
        if d and w:
            mac = mac_matrix(np.column_stack([m.shape[idx] for m in w]),
                             np.column_stack([m.shape[idx] for m in d]),
                             M[np.ix_(idx, idx)])
            rows, cols = linear_sum_assignment(-mac)
            for r_, c_ in zip(rows, cols):
                pairs.append((len(wet) + r_, len(dry) + c_, float(mac[r_, c_])))
        dry.extend(d)
        wet.extend(w)
    inertia, r_g = MRB[3:, 3:].copy(), np.zeros(3)
    if eccentric:
        # Fossen's convention: the origin stays on the hull axis at the x of the cg; r_g is
        # the offset of the cg from it, the inertia is about the cg
        _, r_g, inertia = mass_properties(M, nodes, 0.0)
        r_g[0] = 0.0
    result = ModalResult(nodes_x=nodes, x_origin=x_cg, model=beam.model, props=beam.props,
                         K=K, M=M, added=added, added_coarse=coarse, dry=dry, wet=wet,
                         pairs=pairs, mass=m_tot, inertia=inertia,
                         displaced_line_density=line, centre_of_gravity=r_g)
    for m in wet:
        if m.kind == 'bending_z' and m.number <= 3:
            xb, ca = ca_distribution(problem, added, m)
            result.ca_distribution[m.name] = (xb - x_cg, ca)
    return result


def eigen_residual(K: np.ndarray, B: np.ndarray, mode: Mode) -> float:
    """‖Kφ − ω²Bφ‖ / ‖Kφ‖ for a mode."""
    lam = (2 * np.pi * mode.freq_hz) ** 2
    kf = K @ mode.shape
    return float(np.linalg.norm(kf - lam * (B @ mode.shape)) / max(np.linalg.norm(kf), 1e-300))

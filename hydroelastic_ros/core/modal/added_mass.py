"""
Fluid added mass on the beam degrees of freedom, from one BEM factorisation per Fourier mode.

Every beam DOF j is one right-hand side of the axisymmetric boundary-element problem
(doc/design.md §3 and §7): the normal velocity on the wetted surface of the unit nodal
shape function. With n = (n_x, n_r) the outward normal, r the surface radius and the DOF
layout of :mod:`.dofs`, the cos γ amplitude of the normal velocity is

* bending in the x–z plane (m = 1):  b = w n_r + r·ry·n_x  (Euler: ry = −w′, the paper's
  surface motion of eq. (4) including the axial motion from section rotation);
* bending in the x–y plane: the same field with (w, ry) → (v, −rz), by axisymmetry;
* axial (m = 0):                     b = u n_x;
* torsion: none (potential flow carries no tangential load).

The added mass is A_ij = −ρ c_m ∫ φ_i b_j r ds (c_0 = 2π, c_1 = π), symmetric and positive
semidefinite. The rigid-body 6×6 is computed from the same factorisation with the rigid
right-hand sides; it must equal Tᵀ A T with T the rigid nodal shapes (a test checks it).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .beam import BeamProperties, interpolate
from .bem import AxisymmetricBEM
from .dofs import NDOF_NODE, RX, RY, RZ, U, V, W
from .geometry import Meridian, Panels


@dataclass(frozen=True)
class FluidProblem:
    """
    Physics inputs of the added-mass problem.

    ``x_waterline`` is the body-x station of the free surface (the wetted part is x ≤ it),
    or None when fully submerged in unbounded fluid. ``free_surface`` is 'none' (only the
    wetted part carries sources, the paper's Case B) or 'phi_zero' (negative coaxial image).
    """

    meridian: Meridian
    rho: float
    x_waterline: float | None = None
    free_surface: str = 'none'

    def __post_init__(self):
        if not (np.isfinite(self.rho) and self.rho > 0):
            raise ValueError(f'fluid density: expected > 0, got {self.rho!r}')
        if self.free_surface not in ('none', 'phi_zero'):
            raise ValueError(f'free_surface: expected none|phi_zero, got {self.free_surface!r}')
        if self.x_waterline is not None and not (
                self.meridian.x_tail < self.x_waterline <= self.meridian.x_nose):
            raise ValueError(f'x_waterline: expected in ({self.meridian.x_tail:g}, '
                             f'{self.meridian.x_nose:g}], got {self.x_waterline!r}')

    @property
    def wetted(self) -> Meridian:
        if self.x_waterline is None or self.x_waterline >= self.meridian.x_nose:
            return self.meridian
        return self.meridian.clip(self.x_waterline)

    def solver(self, n_panels: int) -> tuple[AxisymmetricBEM, Panels]:
        panels = self.wetted.panelize(n_panels)
        image = self.x_waterline if self.free_surface == 'phi_zero' else None
        return AxisymmetricBEM(panels, image_plane_x=image, image_sign=-1.0), panels

    @property
    def wetted_volume(self) -> float:
        return float(self.wetted.volume())

    @property
    def wetted_centroid_x(self) -> float:
        return float(self.wetted.centroid_x())


def plane_dofs(n_nodes: int) -> dict[str, np.ndarray]:
    """
    Return the global DOF indices of each uncoupled group.

    Groups: bending_z (w, ry), bending_y (v, rz), axial (u), torsion (rx); node-major,
    translation before rotation.
    """
    base = NDOF_NODE * np.arange(n_nodes)
    return {
        'bending_z': np.column_stack([base + W, base + RY]).ravel(),
        'bending_y': np.column_stack([base + V, base + RZ]).ravel(),
        'axial': base + U,
        'torsion': base + RX,
    }


@dataclass(frozen=True)
class SurfaceMotion:
    """Normal-velocity right-hand sides of the beam DOFs on the panel collocation points."""

    bz: np.ndarray     # (n_panels, 2 n_nodes): x–z plane DOFs (w, ry), m = 1
    bu: np.ndarray     # (n_panels, n_nodes): axial DOFs, m = 0
    w: np.ndarray      # (n_panels, 2 n_nodes): transverse displacement w at collocation


def surface_motion(panels: Panels, nodes_x: np.ndarray, model: str,
                   props: BeamProperties | None) -> SurfaceMotion:
    """Unit-DOF normal velocities on the wetted panels (see module docstring)."""
    n = len(nodes_x)
    groups = plane_dofs(n)
    xq = np.clip(panels.xc, nodes_x[0], nodes_x[-1])
    f = interpolate(nodes_x, xq, model, props)
    iz, iu = groups['bending_z'], groups['axial']
    w = f['w'][:, iz]
    ry = f['ry'][:, iz]
    bz = w * panels.nr[:, None] + (panels.rc * panels.nx)[:, None] * ry
    bu = f['u'][:, iu] * panels.nx[:, None]
    return SurfaceMotion(bz=bz, bu=bu, w=w)


def rigid_rhs(panels: Panels, origin_x: float) -> tuple[np.ndarray, np.ndarray]:
    """Rigid right-hand sides: m = 0 [surge], m = 1 [heave, pitch] about (origin_x, 0, 0)."""
    d = panels.xc - origin_x
    b0 = panels.nx[:, None]
    b1 = np.column_stack([panels.nr, -d * panels.nr + panels.rc * panels.nx])
    return b0, b1


def assemble_rigid(a_surge: float, a_heave_pitch: np.ndarray) -> np.ndarray:
    """
    Assemble the 6×6 in RIGID_DOFS order from surge and the 2×2 [heave, pitch] block.

    Sway–yaw follows by axisymmetry (sway ↔ heave, yaw ↔ −pitch).
    """
    a = np.zeros((6, 6))
    a[0, 0] = a_surge
    a[2, 2], a[2, 4], a[4, 2], a[4, 4] = (a_heave_pitch[0, 0], a_heave_pitch[0, 1],
                                          a_heave_pitch[1, 0], a_heave_pitch[1, 1])
    a[1, 1], a[5, 5] = a_heave_pitch[0, 0], a_heave_pitch[1, 1]
    a[1, 5] = a[5, 1] = -a_heave_pitch[0, 1]
    return a


@dataclass(frozen=True)
class AddedMass:
    """Added mass on the beam DOFs and on the rigid DOFs, at one panel resolution."""

    beam: np.ndarray          # (6n, 6n)
    rigid: np.ndarray         # (6, 6) about origin_x
    origin_x: float
    n_panels: int
    asymmetry: float          # relative asymmetry of the raw BEM matrices (before symmetrising)
    solver: AxisymmetricBEM | None = field(default=None, repr=False, compare=False)
    panels: Panels | None = field(default=None, repr=False, compare=False)
    motion: SurfaceMotion | None = field(default=None, repr=False, compare=False)


def beam_added_mass(problem: FluidProblem, nodes_x: np.ndarray, model: str,
                    props: BeamProperties | None, *, n_panels: int,
                    origin_x: float) -> AddedMass:
    """Added-mass matrix on the beam DOFs and the 6×6 rigid matrix, one LU per m."""
    bem, panels = problem.solver(n_panels)
    sm = surface_motion(panels, nodes_x, model, props)
    b0, b1 = rigid_rhs(panels, origin_x)
    nz, nu = sm.bz.shape[1], sm.bu.shape[1]
    res1 = bem.added_mass(1, np.hstack([sm.bz, b1]), problem.rho)
    res0 = bem.added_mass(0, np.hstack([sm.bu, b0]), problem.rho)
    a1, a0 = _matrix(res1), _matrix(res0)
    n = len(nodes_x)
    g = plane_dofs(n)
    A = np.zeros((NDOF_NODE * n, NDOF_NODE * n))
    az = a1[:nz, :nz]
    A[np.ix_(g['bending_z'], g['bending_z'])] = az
    flip = np.tile([1.0, -1.0], n)          # (w, ry) → (v, −rz)
    A[np.ix_(g['bending_y'], g['bending_y'])] = az * np.outer(flip, flip)
    A[np.ix_(g['axial'], g['axial'])] = a0[:nu, :nu]
    rigid = assemble_rigid(a0[nu, nu], a1[nz:, nz:])
    asym = max(_asymmetry(res1), _asymmetry(res0))
    return AddedMass(beam=A, rigid=rigid, origin_x=origin_x, n_panels=n_panels, asymmetry=asym,
                     solver=bem, panels=panels, motion=sm)


def _matrix(res) -> np.ndarray:
    return np.asarray(getattr(res, 'matrix', res), dtype=float)


def _asymmetry(res) -> float:
    return float(getattr(res, 'asymmetry', 0.0))


def rigid_added_mass(problem: FluidProblem, *, n_panels: int, origin_x: float) -> np.ndarray:
    """Return the 6×6 rigid added mass alone (no structure), about (origin_x, 0, 0)."""
    bem, panels = problem.solver(n_panels)
    b0, b1 = rigid_rhs(panels, origin_x)
    a0 = _matrix(bem.added_mass(0, b0, problem.rho))
    a1 = _matrix(bem.added_mass(1, b1, problem.rho))
    return assemble_rigid(a0[0, 0], a1)

"""
Degree-of-freedom layout shared by the beam, the fluid coupling, the modes and the stepper.

Body frame ``base_link`` is FLU (x toward the nose, y left, z up), origin at the structural
centre of mass of the undeformed body (doc/design.md §2). Beam nodes sit on the x axis.

Each node carries six DOFs, in this order::

    u  (axial, along x)        index 0
    v  (lateral, along y)      index 1
    w  (vertical, along z)     index 2
    rx (torsion about x)       index 3
    ry (section rotation about y)   index 4
    rz (section rotation about z)   index 5

Rotations are right-handed small rotations of the cross-section. For Euler–Bernoulli
bending the section stays normal to the axis, so ``ry = -dw/dx`` and ``rz = +dv/dx``.
A point of the section at (y, z) moves axially by ``u + ry*z - rz*y``.

Global DOF index of (node i, component c) is ``6*i + c``.

Rigid-body DOFs (the six columns of :func:`rigid_shapes`) are surge, sway, heave, roll,
pitch, yaw about the body origin, the order of ``RIGID_DOFS``.
"""
from __future__ import annotations

import numpy as np

NDOF_NODE = 6
U, V, W, RX, RY, RZ = range(6)
RIGID_DOFS = ('surge', 'sway', 'heave', 'roll', 'pitch', 'yaw')


def rigid_shapes(nodes_x: np.ndarray, origin_x: float = 0.0) -> np.ndarray:
    """
    Nodal displacement of the six unit rigid motions about ``(origin_x, 0, 0)``.

    Returns an ``(6 * n_nodes, 6)`` array; column j is the nodal field of unit rigid motion
    ``RIGID_DOFS[j]`` (unit translation in m, unit small rotation in rad).
    A small rotation θ about y moves a point at axial offset d = x - origin_x by
    w = -θ d (and rotates the section by ry = θ); a rotation ψ about z gives v = +ψ d, rz = ψ.
    """
    x = np.asarray(nodes_x, dtype=float)
    n = x.size
    d = x - origin_x
    t = np.zeros((NDOF_NODE * n, 6))
    idx = NDOF_NODE * np.arange(n)
    t[idx + U, 0] = 1.0
    t[idx + V, 1] = 1.0
    t[idx + W, 2] = 1.0
    t[idx + RX, 3] = 1.0
    t[idx + W, 4] = -d
    t[idx + RY, 4] = 1.0
    t[idx + V, 5] = d
    t[idx + RZ, 5] = 1.0
    return t

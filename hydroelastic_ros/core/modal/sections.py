"""
Cross-section properties of the beam model.

Thin- or thick-walled circular tube of outer radius r and wall t (the section is solid where
t ≥ r, e.g. at a cone tip)::

    A  = π (r² − r_i²),           r_i = max(r − t, 0)
    I  = π (r⁴ − r_i⁴) / 4        (about a diameter; I_y = I_z by symmetry)
    J  = 2 I                      (polar, circular section)

Shear coefficient: Cowper (1966, J. Appl. Mech. 33:335) for a hollow circular section,
κ = 6(1+ν)(1+m²)² / [(7+6ν)(1+m²)² + (20+12ν) m²], m = r_i / r; it tends to
2(1+ν)/(4+3ν) ≈ 0.53 for a thin ring and 6(1+ν)/(7+6ν) ≈ 0.89 for a solid disc.

Distributed mass m(x) is given (it lumps skin, frames and equipment); its rotary inertia per
length (for Timoshenko bending and torsion) assumes it sits on the wall: ρI = m (r² + r_i²)/4
about a diameter and m (r² + r_i²)/2 about the axis — exact for a uniform tube.
"""
from __future__ import annotations

import numpy as np

from .beam import BeamProperties


def tube_geometry(r_outer: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Area A, second moment I and inner radius r_i of circular tubes (arrays)."""
    r = np.asarray(r_outer, dtype=float)
    ri = np.maximum(r - np.asarray(t, dtype=float), 0.0)
    area = np.pi * (r ** 2 - ri ** 2)
    inertia = np.pi * (r ** 4 - ri ** 4) / 4.0
    return area, inertia, ri


def cowper_kappa(nu: float, r_outer: np.ndarray, r_inner: np.ndarray) -> np.ndarray:
    """Cowper's shear coefficient of a hollow circular section."""
    m = np.where(r_outer > 0, r_inner / np.maximum(r_outer, 1e-300), 0.0)
    m2 = (1.0 + m ** 2) ** 2
    return 6.0 * (1.0 + nu) * m2 / ((7.0 + 6.0 * nu) * m2 + (20.0 + 12.0 * nu) * m ** 2)


def tube_properties(r_outer: np.ndarray, t: np.ndarray, mass: np.ndarray, *, E: float, G: float,
                    kappa: float | np.ndarray | None = None) -> BeamProperties:
    """
    Per-element beam properties of circular tubes with a given mass per length.

    Parameters
    ----------
    r_outer, t, mass : arrays (n_elem,)
        Outer radius (m), wall thickness (m), mass per length (kg/m) at element midpoints.
    E, G : float
        Young's and shear modulus (Pa).
    kappa : float or array, optional
        Shear coefficient; default Cowper's value with ν = E/2G − 1.

    """
    r = np.maximum(np.asarray(r_outer, dtype=float), 1e-6)
    area, inertia, ri = tube_geometry(r, t)
    if kappa is None:
        nu = E / (2.0 * G) - 1.0
        kappa = cowper_kappa(nu, r, ri)
    kappa = np.broadcast_to(np.asarray(kappa, dtype=float), r.shape)
    mass = np.asarray(mass, dtype=float)
    rg2 = (r ** 2 + ri ** 2) / 4.0
    return BeamProperties(EA=E * area, EIy=E * inertia, EIz=E * inertia,
                          GAy=kappa * G * area, GAz=kappa * G * area, GJ=G * 2.0 * inertia,
                          mass=mass, rot_y=mass * rg2, rot_z=mass * rg2, polar=mass * 2.0 * rg2)


def section_properties(EI: np.ndarray, EA: np.ndarray, GJ: np.ndarray, GA: np.ndarray | None,
                       mass: np.ndarray, r_outer: np.ndarray) -> BeamProperties:
    """Per-element properties from explicit section stiffnesses (rotary inertia as a wall)."""
    r = np.asarray(r_outer, dtype=float)
    mass = np.asarray(mass, dtype=float)
    rg2 = r ** 2 / 2.0
    GA = np.asarray(GA if GA is not None else 1e6 * np.asarray(EA), dtype=float)
    EI = np.asarray(EI, dtype=float)
    return BeamProperties(EA=np.asarray(EA, dtype=float), EIy=EI, EIz=EI.copy(), GAy=GA,
                          GAz=GA.copy(), GJ=np.asarray(GJ, dtype=float), mass=mass,
                          rot_y=mass * rg2, rot_z=mass * rg2, polar=mass * 2.0 * rg2)

"""
Manoeuvring hydrodynamics of a slender hull, as the data the stepper needs (doc/design.md §4.1).

A :class:`HullHydrodynamics` describes the viscous loads that potential flow (the added mass,
which stays in the mass matrix) does not give: axial drag, sectional cross-flow drag, hull
lift and fins. Every value is resolved: a body file may leave any of them out, and
:mod:`...io.files.body` fills it from the geometry by a cited semi-empirical formula, recording in
:attr:`HullHydrodynamics.provenance` where each value came from. The stepper applies the
loads on strips along the beam, from the local velocity of each section relative to the water
(rigid motion plus elastic velocity minus the current), as consistent nodal loads.

Conventions: body frame ``base_link`` (FLU); stations are body x (m) from the origin; the hull
axis is the line y = 0, z = :attr:`HullHydrodynamics.axis_z_m`. Core layer: numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

__all__ = ['Fin', 'HullHydrodynamics']


@dataclass(frozen=True)
class Fin:
    """
    One fin (a rudder, a stern plane, a canard), a lifting surface on the hull.

    ``roll_deg`` is the roll angle about the body x axis of the fin's span direction, measured
    from +y toward +z: 0 is a horizontal fin pointing to port (+y, it lifts along z), 90 a
    vertical fin pointing up (+z, it lifts along y). Its lift acts along the fin's normal
    n = (0, −sin φ, cos φ), from the angle of attack of the local flow in the plane of x and n;
    beyond ``stall_deg`` the lift is held at its stall value. Drag is
    ½ ρ A V² (cd0 + C_L² / (π e AR)).
    """

    name: str
    x_m: float
    roll_deg: float
    area_m2: float
    lift_slope_per_rad: float
    stall_deg: float
    span_m: float
    cd0: float = 0.0
    efficiency: float = 0.9

    def __post_init__(self) -> None:
        for name in ('x_m', 'roll_deg', 'area_m2', 'lift_slope_per_rad', 'stall_deg', 'span_m',
                     'cd0', 'efficiency'):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f'fin {self.name}: {name} must be a finite number, got {v!r}')
        if self.area_m2 <= 0 or self.span_m <= 0:
            raise ValueError(f'fin {self.name}: area_m2 and span_m must be > 0')
        if self.lift_slope_per_rad < 0 or self.cd0 < 0:
            raise ValueError(f'fin {self.name}: lift_slope_per_rad and cd0 must be >= 0')
        if not 0 < self.stall_deg < 90:
            raise ValueError(f'fin {self.name}: stall_deg must be in (0, 90), got '
                             f'{self.stall_deg}')
        if not 0 < self.efficiency <= 1:
            raise ValueError(f'fin {self.name}: efficiency must be in (0, 1]')

    @property
    def aspect_ratio(self) -> float:
        """Return the aspect ratio, span² / area."""
        return self.span_m ** 2 / self.area_m2

    @property
    def normal(self) -> np.ndarray:
        """Return the unit normal of the fin plane in the body frame (its lift direction)."""
        phi = math.radians(self.roll_deg)
        return np.array([0.0, -math.sin(phi), math.cos(phi)])


@dataclass(frozen=True, eq=False)
class HullHydrodynamics:
    """
    The resolved viscous loads of a hull (see the module docstring).

    Strips: ``strip_x_m`` (n,) body-x stations of the strip centres, ``strip_length_m`` (n,)
    their lengths (they tile the hull), ``strip_diameter_m`` (n,) the local diameter 2 r(x),
    ``strip_cdc`` (n,) the sectional cross-flow drag coefficient; the cross-flow force per
    unit length is −½ ρ C_dc(x) 2r(x) |v_n| v_n with v_n the section's velocity normal to the
    axis relative to the water.

    Axial drag: X = −½ ρ ``axial_cd`` ``axial_area_m2`` |u_r| u_r, spread over the strips in
    proportion to their wetted surface (skin friction and form drag act along the hull).

    Hull lift (the viscous lift of the body, Jorgensen's / Hoerner's slender-body normal
    force, which potential flow gives as a pure moment): a force normal to the axis of
    −½ ρ ``hull_lift_coefficient`` ``hull_lift_area_m2`` u_r v_n at ``hull_lift_x_m``.
    """

    density_kg_m3: float
    axial_cd: float
    axial_area_m2: float
    strip_x_m: np.ndarray
    strip_length_m: np.ndarray
    strip_diameter_m: np.ndarray
    strip_cdc: np.ndarray
    hull_lift_coefficient: float = 0.0
    hull_lift_area_m2: float = 0.0
    hull_lift_x_m: float = 0.0
    fins: tuple[Fin, ...] = ()
    axis_z_m: float = 0.0
    provenance: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        for name in ('strip_x_m', 'strip_length_m', 'strip_diameter_m', 'strip_cdc'):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 1 or not np.all(np.isfinite(a)):
                raise ValueError(f'hydrodynamics: {name} must be a finite 1-D array')
            object.__setattr__(self, name, a)
        n = self.strip_x_m.size
        if any(getattr(self, k).size != n
               for k in ('strip_length_m', 'strip_diameter_m', 'strip_cdc')):
            raise ValueError('hydrodynamics: the strip arrays must have one length')
        if np.any(self.strip_length_m <= 0) or np.any(self.strip_diameter_m < 0) or \
                np.any(self.strip_cdc < 0):
            raise ValueError('hydrodynamics: strip lengths must be > 0, diameters and '
                             'cross-flow coefficients >= 0')
        for name in ('density_kg_m3', 'axial_cd', 'axial_area_m2', 'hull_lift_coefficient',
                     'hull_lift_area_m2', 'hull_lift_x_m', 'axis_z_m'):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ValueError(f'hydrodynamics: {name} must be finite, got {v!r}')
        if self.density_kg_m3 <= 0 or self.axial_cd < 0 or self.axial_area_m2 < 0 or \
                self.hull_lift_coefficient < 0 or self.hull_lift_area_m2 < 0:
            raise ValueError('hydrodynamics: density must be > 0 and the coefficients and '
                             'areas >= 0')
        object.__setattr__(self, 'fins', tuple(self.fins))

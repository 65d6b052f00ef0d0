"""
Semi-empirical viscous coefficients of a slender hull, estimated from its geometry alone.

These are the defaults of a body file's ``hydrodynamics:`` section (doc/design.md §4.1): each
function gives one coefficient from the meridian's numbers and names its source. They are
estimates for a first model of a vehicle, good to a factor of order 1.5 (see the REMUS 100
comparison in the README); a vehicle with measured or published coefficients should give
them. Core layer: numpy only.

Sources
-------
- ITTC (1957), *Proc. 8th International Towing Tank Conference*, Madrid: the model–ship
  correlation line C_f = 0.075 / (log10 Re − 2)².
- S. F. Hoerner (1965), *Fluid-Dynamic Drag*, Hoerner Fluid Dynamics: ch. 6 (streamlined
  bodies of revolution: the form factor on the wetted-area friction coefficient), ch. 3
  (base drag of a blunt base behind a turbulent boundary layer; the subcritical 2-D cross-flow
  drag of a circular cylinder, about 1.2).
- H. J. Allen and E. W. Perkins (1951), *A study of effects of viscosity on flow over slender
  inclined bodies of revolution*, NACA Report 1048: the viscous cross-flow term η C_dc with
  the finite-length factor η of a circular cylinder against its fineness ratio.
- L. H. Jorgensen (1977), *Prediction of static aerodynamic characteristics for slender bodies
  alone and with lifting surfaces to very high angles of attack*, NASA TR R-474: the normal
  force C_N = (A_b/A_r) sin 2α cos(α/2) + η C_dc (A_p/A_r) sin² α.
- H. B. Helmbold (1942), *Der unverwundene Ellipsenflügel als tragende Ankerfläche*,
  Jahrbuch 1942 der deutschen Luftfahrtforschung, I 111–113: the lift-curve slope of a
  low-aspect-ratio wing, a = 2π A / (2 + √(A² + 4)), which tends to Prandtl's lifting-line
  2π A / (A + 2) for a large aspect ratio and to Jones's slender-wing π A / 2 for a small one.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = [
    'ittc57_friction',
    'hoerner_form_factor',
    'base_drag_coefficient',
    'axial_drag_coefficient',
    'crossflow_eta',
    'crossflow_cdc',
    'jorgensen_lift_slope',
    'helmbold_lift_slope',
    'fin_cd0',
    'CYLINDER_CDC_2D',
    'FIN_THICKNESS_RATIO',
    'WATER_KINEMATIC_VISCOSITY',
]

#: Subcritical 2-D cross-flow drag coefficient of a circular cylinder (Hoerner 1965, ch. 3).
CYLINDER_CDC_2D = 1.2
#: Thickness ratio of a fin section assumed by :func:`fin_cd0`.
FIN_THICKNESS_RATIO = 0.12
#: Kinematic viscosity of fresh water at 20 °C (m²/s); sea water at 15 °C is 1.19e-6.
WATER_KINEMATIC_VISCOSITY = 1.0e-6

# Allen & Perkins (1951), finite-length factor η of a circular cylinder in cross flow against
# its fineness ratio l/d (as reproduced by Jorgensen 1977): constant beyond the ends.
_ETA_FINENESS = np.array([5.0, 10.0, 20.0, 40.0])
_ETA = np.array([0.62, 0.66, 0.74, 0.82])


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f'{name} = {value!r}; expected a finite number > 0')
    return v


def ittc57_friction(reynolds: float) -> float:
    """
    Return the ITTC-1957 skin-friction coefficient C_f = 0.075 / (log10 Re − 2)².

    ITTC (1957); valid for a turbulent boundary layer, Re above about 1e5.
    """
    re = _positive('reynolds', reynolds)
    if re <= 1e3:
        raise ValueError(f'reynolds = {reynolds!r}; expected > 1e3 (turbulent friction line)')
    return 0.075 / (math.log10(re) - 2.0) ** 2


def hoerner_form_factor(fineness: float) -> float:
    """
    Return Hoerner's form factor of a streamlined body of revolution, 1 + 1.5 (d/l)^1.5 + 7 (d/l)³.

    Hoerner (1965) ch. 6: the drag on the wetted area is C_f times this factor, the excess
    over flat-plate friction being the supervelocity and pressure drag of the forebody.
    """
    dl = 1.0 / _positive('fineness', fineness)
    return 1.0 + 1.5 * dl ** 1.5 + 7.0 * dl ** 3


def base_drag_coefficient(base_ratio: float, forebody_cd: float) -> float:
    """
    Return the base drag on the frontal area, 0.029 (d_b/d)³ / √C_D,fore.

    Hoerner (1965) ch. 3: the base pressure behind a blunt base of diameter d_b on a body of
    largest diameter d, with a turbulent boundary layer whose forebody drag coefficient (on
    the frontal area) is C_D,fore. Zero for a body that closes at the tail.
    """
    b = float(base_ratio)
    if not (math.isfinite(b) and 0.0 <= b <= 1.0):
        raise ValueError(f'base_ratio = {base_ratio!r}; expected 0..1')
    return 0.029 * b ** 3 / math.sqrt(_positive('forebody_cd', forebody_cd))


def axial_drag_coefficient(*, length: float, diameter: float, wetted_area: float,
                           base_diameter: float, reynolds: float) -> dict:
    """
    Return the axial drag coefficient on the frontal area π d²/4, and its parts.

    C_D = C_f(Re) F(l/d) S_wet / A_f + C_D,base (Hoerner 1965 ch. 6 and ch. 3; ITTC 1957),
    with Re = U l / ν at the stated speed. Returns a dict with ``cd``, ``cf``,
    ``form_factor``, ``forebody_cd`` and ``base_cd``.
    """
    l_ = _positive('length', length)
    d = _positive('diameter', diameter)
    s = _positive('wetted_area', wetted_area)
    area = math.pi * d * d / 4.0
    cf = ittc57_friction(reynolds)
    ff = hoerner_form_factor(l_ / d)
    fore = cf * ff * s / area
    base = base_drag_coefficient(min(max(base_diameter / d, 0.0), 1.0), fore)
    return {'cd': fore + base, 'cf': cf, 'form_factor': ff, 'forebody_cd': fore,
            'base_cd': base}


def crossflow_eta(fineness: float) -> float:
    """
    Return the finite-length cross-flow factor η(l/d) of Allen & Perkins (1951).

    Linear in the tabulated points (l/d, η) = (5, 0.62), (10, 0.66), (20, 0.74), (40, 0.82);
    held constant outside 5..40 (below l/d = 5 the factor falls further; a hull is rarely that
    stubby).
    """
    return float(np.interp(_positive('fineness', fineness), _ETA_FINENESS, _ETA))


def crossflow_cdc(fineness: float) -> float:
    """
    Return the sectional cross-flow drag coefficient η(l/d) · 1.2 of a finite cylinder.

    Allen & Perkins (1951) viscous cross-flow with Hoerner's (1965, ch. 3) subcritical
    cylinder value; Jorgensen (1977) uses the same product η C_dc.
    """
    return crossflow_eta(fineness) * CYLINDER_CDC_2D


def jorgensen_lift_slope(base_area: float, reference_area: float) -> float:
    """
    Return the linear normal-force slope dC_N/dα = 2 A_b / A_r at α = 0 (per rad).

    The first term of Jorgensen's (1977) normal force, (A_b/A_r) sin 2α cos(α/2), at small
    α: the slender-body lift that the separated flow behind a blunt base of area A_b leaves on
    the body (potential flow about the closed body gives none, only the Munk moment). It acts
    at the base. Zero for a hull that closes at the tail; the viscous part
    η C_dc (A_p/A_r) sin² α is the cross-flow on the strips.
    """
    return 2.0 * max(float(base_area), 0.0) / _positive('reference_area', reference_area)


def helmbold_lift_slope(aspect_ratio: float) -> float:
    """
    Return Helmbold's (1942) lift-curve slope 2π A / (2 + √(A² + 4)) (per rad).

    For a fin on a hull, pass the effective aspect ratio, twice the exposed panel's (the hull
    acts as a reflection plane), as Prestero (2001) does after Whicker & Fehlner (1958).
    """
    a = _positive('aspect_ratio', aspect_ratio)
    return 2.0 * math.pi * a / (2.0 + math.sqrt(a * a + 4.0))


def fin_cd0(reynolds_chord: float) -> float:
    """
    Return a fin's zero-lift drag 2 C_f(Re_c) [1 + 2 t/c + 60 (t/c)⁴] (per planform area).

    Both sides wetted, ITTC (1957) friction at the chord Reynolds number, and Hoerner's
    (1965, ch. 6) thickness correction of a streamlined section, for t/c =
    :data:`FIN_THICKNESS_RATIO` (a NACA 0012-like control surface).
    """
    tc = FIN_THICKNESS_RATIO
    return 2.0 * ittc57_friction(reynolds_chord) * (1.0 + 2.0 * tc + 60.0 * tc ** 4)

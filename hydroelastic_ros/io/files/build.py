"""
From a validated :class:`~.body.Body` to the core's beam, fluid and hydrodynamics objects.

:func:`resolve_hydrodynamics` turns the body's ``hydrodynamics:`` section into a resolved
:class:`~...core.loads.hydrodynamics.HullHydrodynamics` on the beam's stations, every value either
given or defaulted from the geometry (:mod:`...core.loads.hydro_coefficients`), with its
provenance.

:func:`check_solvable` is the last gate before a solve: it builds both problems, panels
the wetted meridian, and refuses a mesh whose estimated memory exceeds
:func:`memory_budget_bytes`, each as one :class:`~..errors.BodyError` line.
"""
from __future__ import annotations

import math
import os

import numpy as np

from .body import Body
from ..errors import BodyError
from ...core.loads import hydro_coefficients as hc
from ...core.loads.hydrodynamics import Fin, HullHydrodynamics
from ...core.modal.added_mass import FluidProblem
from ...core.modal.beam import LumpedMass
from ...core.modal.sections import section_properties, tube_properties
from ...core.modal.wet_modes import BeamModel, solve_memory_bytes

#: Fixed cap of the memory a solve may use (bytes); the budget is the smaller of this and
#: half the physical memory. The default mesh of the paper body needs about 0.2 GB.
MEMORY_CAP_BYTES = 8 * 1024 ** 3


def beam_nodes(body: Body) -> np.ndarray:
    """
    Uniform nodes over the body length, with a node at every lumped-mass station.

    A grid node closer than 0.3 spacing to a station (and not an end) is dropped, so
    elements stay between 0.3 and 1.3 times the nominal length.
    """
    mer = body.meridian
    grid = np.linspace(mer.x_tail, mer.x_nose, body.elements + 1)
    if body.structure is None or not body.structure.lumped_masses:
        return grid
    h = mer.length / body.elements
    stations = np.unique([lm.x_m for lm in body.structure.lumped_masses])
    keep = [x for i, x in enumerate(grid)
            if i in (0, len(grid) - 1) or np.min(np.abs(stations - x)) >= 0.3 * h]
    nodes = np.unique(np.concatenate([keep, stations]))
    # stations within 0.3 h of an end collapse onto the end node
    nodes = nodes[(nodes == grid[0]) | (nodes == grid[-1]) |
                  ((nodes - grid[0] >= 0.3 * h) & (grid[-1] - nodes >= 0.3 * h))]
    return nodes


def _element_mean(f, nodes: np.ndarray) -> np.ndarray:
    g, wts = np.polynomial.legendre.leggauss(4)
    a, b = nodes[:-1], nodes[1:]
    xs = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * g[None, :]
    return (f(xs.ravel()).reshape(xs.shape) @ wts) * 0.5


def beam_model(body: Body) -> BeamModel | None:
    """Return the beam finite-element model of ``body`` (None without a structure block)."""
    s = body.structure
    if s is None:
        return None
    nodes = beam_nodes(body)
    r = _element_mean(body.meridian.radius, nodes)
    mass = _element_mean(s.mass_per_length_kg_m, nodes)
    if s.wall_thickness_m is not None:
        t = _element_mean(s.wall_thickness_m, nodes)
        props = tube_properties(r, t, mass, E=s.youngs_modulus_pa, G=s.shear_modulus_pa,
                                kappa=s.shear_coefficient)
    else:
        sec = s.section
        ga = _element_mean(sec['GA_N'], nodes) if 'GA_N' in sec else None
        props = section_properties(_element_mean(sec['EI_Nm2'], nodes),
                                   _element_mean(sec['EA_N'], nodes),
                                   _element_mean(sec['GJ_Nm2'], nodes), ga, mass, r)
    lumped = tuple(LumpedMass(node=int(np.argmin(np.abs(nodes - lm.x_m))), mass=lm.mass_kg,
                              z=lm.z_m)
                   for lm in s.lumped_masses)
    return BeamModel(nodes_x=nodes, props=props, model=s.model, lumped=lumped)


def fluid_problem(body: Body) -> FluidProblem:
    """Return the added-mass problem of ``body`` at its immersion."""
    return FluidProblem(meridian=body.meridian, rho=body.density_kg_m3,
                        x_waterline=body.x_waterline, free_surface=body.free_surface)


def memory_budget_bytes() -> int:
    """Return the memory a solve may use: min(:data:`MEMORY_CAP_BYTES`, physical / 2)."""
    try:
        physical = os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES')
    except (ValueError, OSError, AttributeError):
        physical = 2 * MEMORY_CAP_BYTES
    return int(min(MEMORY_CAP_BYTES, physical // 2))


def check_solvable(body: Body) -> tuple[FluidProblem, BeamModel | None]:
    """
    Build the fluid and beam problems of ``body`` and refuse what cannot be solved.

    Returns
    -------
    (FluidProblem, BeamModel or None)

    Raises
    ------
    BodyError
        The wetted part is degenerate, the panels are fewer than 2 per meridian segment, the
        beam properties are out of range, or the estimated memory of the solve exceeds the
        budget (the message gives both figures).

    """
    try:
        problem = fluid_problem(body)
        wetted = problem.wetted
    except ValueError as exc:
        raise BodyError(f'{body.name}: wetted part at fraction {body.wetted_fraction:g}: '
                        f'{exc}') from None
    n_seg = len(wetted.segments)
    if body.panels < 2 * n_seg:
        raise BodyError(f'mesh.panels: the wetted meridian has {n_seg} segments (corners cut '
                        f'it), which need at least {2 * n_seg} panels, got {body.panels}')
    try:
        wetted.panelize(body.panels)
        beam = beam_model(body)
    except ValueError as exc:
        raise BodyError(f'{body.name}: {exc}') from None
    n_nodes = beam.nodes_x.size if beam is not None else 0
    need = solve_memory_bytes(n_nodes, body.panels,
                              image=problem.free_surface == 'phi_zero'
                              and problem.x_waterline is not None)
    budget = memory_budget_bytes()
    if need > budget:
        raise BodyError(f'mesh: {body.panels} panels and {max(n_nodes - 1, 0)} elements need '
                        f'about {need / 1e9:.3g} GB, more than the budget of '
                        f'{budget / 1e9:.3g} GB; reduce mesh.panels or mesh.elements')
    return problem, beam


def check_family_solvable(body: Body, fractions) -> tuple[list[FluidProblem | None],
                                                          BeamModel]:
    """
    Build the fluid problem at every wetted fraction of a family, and the beam once.

    ``fractions`` are checked already (:func:`~.family.check_fractions`); s = 0 gives None
    (out of the water: no fluid). Each wetted fraction passes :func:`check_solvable` at the
    body's panel count, so a family refuses what a single basis at that fraction refuses.

    Raises
    ------
    BodyError
        No structure block, or a fraction that :func:`check_solvable` refuses.

    """
    if body.structure is None:
        raise BodyError(f'{body.name}: a basis family needs a structure block')
    problems: list[FluidProblem | None] = []
    beam = None
    for s in fractions:
        if s == 0:
            problems.append(None)
            continue
        problem, b = check_solvable(body.with_immersion(wetted_fraction=float(s)))
        beam = b if beam is None else beam
        problems.append(problem)
    return problems, beam


# --------------------------------------------------------------------------- hydrodynamics

#: Defaults of the hydrodynamics section that are not estimated from the geometry.
DEFAULT_REFERENCE_SPEED = 2.0       # m/s, a typical AUV cruise (REMUS 100: 1.5 m/s)
DEFAULT_FIN_ASPECT_RATIO = 1.0      # exposed span²/area of a typical AUV fin (REMUS 100: 1.1)
DEFAULT_STALL_DEG = 15.0            # a low-aspect-ratio fin stalls late; 10..20 degrees
DEFAULT_FIN_EFFICIENCY = 0.9        # span efficiency of the induced drag (core default)


def lateral_wetted_area(body: Body, n: int = 4000) -> float:
    """Return the wetted lateral surface ∫ 2π r ds, flat end faces excluded (m²)."""
    mer = body.meridian
    x_end = mer.x_nose if body.x_waterline is None else min(body.x_waterline, mer.x_nose)
    x = np.linspace(mer.x_tail, x_end, n + 1)
    r = mer.radius(x)
    r[0], r[-1] = mer.radius(x[0] + 1e-9 * mer.length), mer.radius(x[-1] - 1e-9 * mer.length)
    ds = np.hypot(np.diff(x), np.diff(r))
    return float(np.sum(np.pi * (r[1:] + r[:-1]) * ds))


def _wet_mean(f, body: Body, nodes: np.ndarray) -> np.ndarray:
    """Element means of f(x) over the wetted part (0 above the waterline), 5-point Gauss."""
    g, wts = np.polynomial.legendre.leggauss(5)
    a, b = nodes[:-1], nodes[1:]
    xs = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * g[None, :]
    v = f(xs.ravel()).reshape(xs.shape)
    if body.x_waterline is not None:
        v = v * (xs <= body.x_waterline)
    return (v @ wts) * 0.5


def resolve_hydrodynamics(body: Body, nodes_x: np.ndarray, x_origin: float) -> HullHydrodynamics:
    """
    Return the resolved hull hydrodynamics of ``body`` on the beam nodes ``nodes_x``.

    ``nodes_x`` are body-file x; the result is in the body frame (x − ``x_origin``). Strips:
    one per beam element, centred on its midpoint (the stations of the modes), of the
    element's length, with diameter the element mean of 2 r(x) over the wetted part and the
    sectional cross-flow coefficient at the midpoint. Every default and its source is in the
    provenance (``"given"`` or ``"default: ..."``).
    """
    spec = body.hydrodynamics
    if spec is None:
        raise ValueError('resolve_hydrodynamics: the body has no hydrodynamics section')
    mer = body.meridian
    nodes = np.asarray(nodes_x, dtype=float)
    prov: dict[str, str] = {}
    length, d = mer.length, 2.0 * mer.max_radius
    fineness = length / d
    frontal = math.pi * d * d / 4.0

    def pick(name, value, default, why):
        prov[name] = 'given' if value is not None else f'default: {why}'
        return float(value) if value is not None else float(default)

    speed = pick('reference_speed_m_s', spec.reference_speed_m_s, DEFAULT_REFERENCE_SPEED,
                 'a typical AUV cruise speed, for the Reynolds number of the defaults')
    nu = pick('kinematic_viscosity_m2_s', spec.kinematic_viscosity_m2_s,
              hc.WATER_KINEMATIC_VISCOSITY, 'fresh water at 20 C')
    re = speed * length / nu
    area = pick('axial_area_m2', spec.axial_area_m2, frontal, 'frontal area pi d^2/4 of the '
                'largest diameter')
    if spec.axial_cd is not None:
        cd, prov['axial_cd'] = spec.axial_cd, 'given'
    else:
        parts = hc.axial_drag_coefficient(length=length, diameter=d,
                                          wetted_area=lateral_wetted_area(body),
                                          base_diameter=2.0 * float(mer.radius(mer.x_tail)),
                                          reynolds=re)
        cd = parts['cd'] * frontal / area if area > 0 else 0.0
        prov['axial_cd'] = (
            f'default: C_f (1 + 1.5 (d/l)^1.5 + 7 (d/l)^3) S_wet/A_f + 0.029 (d_b/d)^3 / '
            f'sqrt(C_D,fore) (Hoerner 1965 ch. 6 and ch. 3), C_f ITTC-1957 at Re = '
            f'{re:.3g}: C_f {parts["cf"]:.4g}, forebody {parts["forebody_cd"]:.4g}, base '
            f'{parts["base_cd"]:.4g} on the frontal area')
    mid = 0.5 * (nodes[:-1] + nodes[1:])
    diameter = _wet_mean(lambda x: 2.0 * mer.radius(x), body, nodes)
    if spec.crossflow_cdc is not None:
        cdc = spec.crossflow_cdc(mid)
        prov['strip_cdc'] = 'given'
    else:
        cdc = np.full(mid.size, hc.crossflow_cdc(fineness))
        prov['strip_cdc'] = (f'default: eta(l/d) * 1.2 = {hc.crossflow_eta(fineness):.4g} * '
                             f'1.2 at l/d = {fineness:.3g} (Allen & Perkins 1951 finite-length '
                             f'factor; Hoerner 1965 ch. 3 subcritical cylinder)')
    prov['strips'] = ('default: one per beam element, centred on its midpoint; diameter = the '
                      'element mean of 2 r(x) over the wetted part')
    lift_area = pick('hull_lift_area_m2', spec.hull_lift_area_m2, frontal,
                     'frontal area pi d^2/4')
    base_area = math.pi * float(mer.radius(mer.x_tail)) ** 2
    lift = pick('hull_lift_coefficient', spec.hull_lift_coefficient,
                hc.jorgensen_lift_slope(base_area, lift_area),
                'dC_N/dalpha = 2 A_base/A_ref, the linear term of Jorgensen (1977) NASA TR '
                'R-474 (the lift a blunt base leaves; 0 for a closed tail)')
    lift_x = pick('hull_lift_x_m', spec.hull_lift_x_m, mer.x_tail,
                  'at the base (tail face), where the Jorgensen base term acts')
    fins = []
    for f in spec.fins:
        key = f'fins.{f.name}'
        if f.span_m is not None:
            span, prov[f'{key}.span_m'] = f.span_m, 'given'
        else:
            ar = f.aspect_ratio if f.aspect_ratio is not None else DEFAULT_FIN_ASPECT_RATIO
            span = math.sqrt(ar * f.area_m2)
            prov[f'{key}.span_m'] = ('default: sqrt(AR * area), AR given' if f.aspect_ratio
                                     is not None else f'default: sqrt(AR * area), AR = '
                                     f'{DEFAULT_FIN_ASPECT_RATIO:g} (a typical AUV fin)')
        ar_eff = 2.0 * span * span / f.area_m2
        slope = pick(f'{key}.lift_slope_per_rad', f.lift_slope_per_rad,
                     hc.helmbold_lift_slope(ar_eff),
                     f'Helmbold (1942) 2 pi A/(2 + sqrt(A^2 + 4)) at the effective aspect ratio '
                     f'A = 2 span^2/area = {ar_eff:.3g} (the hull as a reflection plane)')
        chord_re = speed * (f.area_m2 / span) / nu
        cd0 = pick(f'{key}.cd0', f.cd0, hc.fin_cd0(max(chord_re, 1e4)),
                   f'2 C_f (1 + 2 t/c + 60 (t/c)^4), t/c = {hc.FIN_THICKNESS_RATIO:g}, ITTC-1957 '
                   f'at the chord Re = {chord_re:.3g} (Hoerner 1965 ch. 6)')
        stall = pick(f'{key}.stall_deg', f.stall_deg, DEFAULT_STALL_DEG,
                     'a low-aspect-ratio fin stalls late (10..20 degrees)')
        eff = pick(f'{key}.efficiency', f.efficiency, DEFAULT_FIN_EFFICIENCY,
                   'span efficiency of the induced drag')
        prov[f'{key}.x_m'] = prov[f'{key}.roll_deg'] = prov[f'{key}.area_m2'] = 'given'
        try:
            fins.append(Fin(name=f.name, x_m=f.x_m - x_origin, roll_deg=f.roll_deg,
                            area_m2=f.area_m2, lift_slope_per_rad=slope, stall_deg=stall,
                            span_m=span, cd0=cd0, efficiency=eff))
        except ValueError as exc:
            raise BodyError(f'hydrodynamics.fins: {exc}') from None
    try:
        return HullHydrodynamics(
            density_kg_m3=body.density_kg_m3, axial_cd=float(cd), axial_area_m2=area,
            strip_x_m=mid - x_origin, strip_length_m=np.diff(nodes), strip_diameter_m=diameter,
            strip_cdc=np.asarray(cdc, dtype=float), hull_lift_coefficient=lift,
            hull_lift_area_m2=lift_area, hull_lift_x_m=lift_x - x_origin, fins=tuple(fins),
            axis_z_m=0.0, provenance=prov)
    except ValueError as exc:
        raise BodyError(f'hydrodynamics: {exc}') from None

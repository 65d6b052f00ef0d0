"""
From a validated :class:`~.body.Body` to the core's beam and fluid problem objects.

:func:`check_solvable` is the last gate before a solve: it builds both problems, panels
the wetted meridian, and refuses a mesh whose estimated memory exceeds
:func:`memory_budget_bytes`, each as one :class:`~.errors.BodyError` line.
"""
from __future__ import annotations

import os

import numpy as np

from .body import Body
from .errors import BodyError
from ..core.added_mass import FluidProblem
from ..core.beam import LumpedMass
from ..core.sections import section_properties, tube_properties
from ..core.wet_modes import BeamModel, solve_memory_bytes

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
    lumped = tuple(LumpedMass(node=int(np.argmin(np.abs(nodes - lm.x_m))), mass=lm.mass_kg)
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

"""From a validated :class:`~.body.Body` to the core's beam and fluid problem objects."""
from __future__ import annotations

import numpy as np

from ..core.added_mass import FluidProblem
from ..core.beam import LumpedMass
from ..core.sections import section_properties, tube_properties
from ..core.wet_modes import BeamModel
from .body import Body


def beam_nodes(body: Body) -> np.ndarray:
    """Uniform nodes over the body length, with a node at every lumped-mass station.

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
    """The beam finite-element model of ``body`` (None without a structure block)."""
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
    """The added-mass problem of ``body`` at its immersion."""
    return FluidProblem(meridian=body.meridian, rho=body.density_kg_m3,
                        x_waterline=body.x_waterline, free_surface=body.free_surface)

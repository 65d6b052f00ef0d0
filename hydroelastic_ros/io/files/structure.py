"""
Section data of a basis for the outer-fibre bending stress (doc/design.md §4.2).

The basis stores the beam's stiffnesses, not its section geometry; the outer radius and the
Young's modulus come from the body YAML kept in the basis provenance (the same element
means that built the beam, :func:`.build.beam_model`). Bodies given by explicit section
stiffnesses without ``youngs_modulus_pa`` have no stress (``None``).
"""
from __future__ import annotations

import numpy as np

from .body import parse_body
from .build import _element_mean, beam_nodes
from ..errors import BodyError

__all__ = ['section_stress_data']


def section_stress_data(basis) -> tuple[np.ndarray | None, float | None]:
    """
    Return ``(outer radius per element (m), Young's modulus (Pa))`` of ``basis``.

    ``(None, None)`` when the provenance has no body text, the body has no Young's modulus,
    or its mesh does not match the basis's nodes.
    """
    text = basis.provenance.get('body_yaml') if isinstance(basis.provenance, dict) else None
    if not text:
        return None, None
    try:
        body = parse_body(text, source='basis provenance')
    except BodyError:
        return None, None
    s = body.structure
    if s is None or s.youngs_modulus_pa is None:
        return None, None
    nodes = beam_nodes(body)
    if nodes.size != np.asarray(basis.nodes_x).size:
        return None, None
    return _element_mean(body.meridian.radius, nodes), float(s.youngs_modulus_pa)

"""
Body description (YAML) → validated, frozen :class:`Body`.

The file describes one slender axisymmetric body::

    name: paper_body                       # optional
    fluid:
      density_kg_m3: 1000.0
    geometry:                              # either `segments` or `points`, tail → nose
      x_tail_m: 0.0                        # optional, default 0
      segments:
        - {type: flat_end, radius_m: 0.25}           # tail disk, axis → radius
        - {type: cylinder, length_m: 3.1, radius_m: 0.25}
        - {type: cone, length_m: 0.2, radius_end_m: 0.0}
      # points: [[x, r], ...]              # polyline; open ends are closed by flat ends
    structure:                             # optional: without it only added mass is computed
      model: timoshenko                    # euler | timoshenko (default euler, as the paper)
      youngs_modulus_pa: 9.8e9
      poisson_ratio: 0.3                   # or shear_modulus_pa
      wall_thickness_m: 0.005              # thin-walled tube; or `section:`
                                           #   {EI_Nm2, EA_N, GA_N, GJ_Nm2}
      shear_coefficient: 0.5               # optional; default Cowper's thin-ring value
      mass_per_length_kg_m: 50.0           # number or [[x, m], ...] (piecewise linear)
      lumped_masses: [{x_m: 0.5, mass_kg: 20.0}]
    immersion:
      wetted_fraction: 1.0                 # 1 = fully submerged; measured from the tail
      free_surface: none                   # none | phi_zero
    mesh:                                  # optional
      elements: 48
      panels: 320

Tabulated quantities (``[[x, value], ...]``) use body x (the geometry's x) and are linear
between points and constant beyond the ends. Every problem raises :class:`BodyError` with a
one-line message naming the key path and the value.

Physical bounds (:data:`BOUNDS`) are checked before anything is solved: a value outside
them is not a body this model describes (or it overflows the solve), e.g. a fluid density
outside 0.1..25,000 kg/m3 or a mass per length outside 1e-6..1e6 kg/m. A ``points:``
meridian holds 2 to 100,000 points; it is cut at its corners (turns above 20 degrees, points
on the axis) into smooth runs, each panelled by arc length, so the panel count does not
depend on how densely the curve is tabulated (:meth:`~..core.geometry.Meridian.from_points`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import hashlib
import math
from pathlib import Path
import reprlib
from typing import Any

import numpy as np
import yaml

from .errors import BodyError
from .yaml_load import describe, read_text, safe_load
from ..core.geometry import EllipseArc, LineSegment, Meridian

SEGMENT_TYPES = ('flat_end', 'cylinder', 'cone', 'ellipsoidal_cap', 'hemispherical_cap')
FREE_SURFACE = ('none', 'phi_zero')
BEAM_MODELS = ('euler', 'timoshenko')

#: Physical bounds (low, high, unit, why) of the body's numbers; see the module docstring.
BOUNDS = {
    'density_kg_m3': (0.1, 2.5e4, 'kg/m3', 'gas at depth to liquid metal'),
    'youngs_modulus_pa': (1e5, 1.2e12, 'Pa', 'soft foam to diamond'),
    'shear_modulus_pa': (3e4, 6e11, 'Pa', 'soft foam to diamond'),
    'wall_thickness_m': (1e-6, 100.0, 'm', '1 um foil to solid'),
    'shear_coefficient': (0.1, 1.0, '', 'Cowper values lie in 0.5..0.9'),
    'mass_per_length_kg_m': (1e-6, 1e6, 'kg/m', 'a thread to 1000 t per metre'),
    'mass_kg': (1e-6, 1e8, 'kg', 'a lumped mass below 100,000 t'),
    'EI_Nm2': (1e-6, 1e16, 'N m2', 'a wire to a super-tanker girder'),
    'GJ_Nm2': (1e-6, 1e16, 'N m2', 'a wire to a super-tanker girder'),
    'EA_N': (1e-3, 1e15, 'N', 'a wire to a super-tanker girder'),
    'GA_N': (1e-3, 1e15, 'N', 'a wire to a super-tanker girder'),
    'x_m': (-1e4, 1e4, 'm', 'a body within 10 km of its origin'),
    'radius_m': (1e-4, 1e3, 'm', '0.1 mm to 1 km'),
    'length_m': (1e-4, 2e4, 'm', '0.1 mm to 20 km'),
    'wetted_fraction': (0.01, 1.0, '', 'at least 1 % of the length wetted'),
}
MAX_POINTS = 100_000        # tabulated meridian or property points
MAX_LUMPED = 10_000         # lumped masses
MAX_NAME = 100              # characters of the body name

_repr = reprlib.Repr()
_repr.maxstring, _repr.maxother, _repr.maxlist, _repr.maxdict, _repr.maxlevel = 40, 40, 4, 3, 2


def _show(value: Any) -> str:
    """Short repr of a user's value (bounded, whatever its size or nesting)."""
    return _repr.repr(value)


@dataclass(frozen=True)
class Tabulated:
    """A quantity along body x: constant, or piecewise linear through ``points``."""

    x: np.ndarray
    values: np.ndarray

    def __call__(self, x: np.ndarray | float) -> np.ndarray:
        return np.interp(np.asarray(x, dtype=float), self.x, self.values)

    @classmethod
    def constant(cls, value: float) -> 'Tabulated':
        return cls(np.array([0.0]), np.array([float(value)]))


@dataclass(frozen=True)
class LumpedMassSpec:
    x_m: float
    mass_kg: float


@dataclass(frozen=True)
class StructureSpec:
    """Structural description; either a thin wall or explicit section properties."""

    model: str
    youngs_modulus_pa: float | None
    shear_modulus_pa: float | None
    wall_thickness_m: Tabulated | None
    section: dict[str, Tabulated] | None
    shear_coefficient: float | None
    mass_per_length_kg_m: Tabulated
    lumped_masses: tuple[LumpedMassSpec, ...]


@dataclass(frozen=True)
class Body:
    """A validated body description."""

    name: str
    meridian: Meridian
    density_kg_m3: float
    structure: StructureSpec | None
    wetted_fraction: float
    free_surface: str
    elements: int
    panels: int
    source_text: str = field(repr=False, default='')

    @property
    def source_sha256(self) -> str:
        return hashlib.sha256(self.source_text.encode()).hexdigest()

    @property
    def x_waterline(self) -> float | None:
        """Station of the free surface on the body axis, or None when fully submerged."""
        if self.wetted_fraction >= 1.0 and self.free_surface == 'none':
            return None
        return self.meridian.x_tail + self.wetted_fraction * self.meridian.length

    def with_immersion(self, *, wetted_fraction: float | None = None,
                       free_surface: str | None = None) -> 'Body':
        """Return a copy with another immersion (validated as in the file)."""
        f = self.wetted_fraction if wetted_fraction is None else _fraction(wetted_fraction,
                                                                           'wetted_fraction')
        s = self.free_surface if free_surface is None else _choice(free_surface, FREE_SURFACE,
                                                                   'free_surface')
        return _replace(self, wetted_fraction=f, free_surface=s)

    def with_beam_model(self, model: str) -> 'Body':
        if self.structure is None:
            raise BodyError('beam model given but the body has no structure block')
        m = _choice(model, BEAM_MODELS, 'beam')
        return _replace(self, structure=_replace(self.structure, model=m))


def _replace(obj, **kw):
    import dataclasses
    return dataclasses.replace(obj, **kw)


# --------------------------------------------------------------------------- validation helpers

def _number(value: Any, path: str, *, low: float | None = None, high: float | None = None,
            low_open: bool = False, integer: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise BodyError(f'{path}: expected a number, got {_show(value)}')
    try:
        v = float(value)
    except OverflowError:
        raise BodyError(f'{path}: expected a finite number, got an integer of '
                        f'{len(str(abs(value)))} digits') from None
    if not math.isfinite(v):
        raise BodyError(f'{path}: expected a finite number, got {value!r}')
    if integer and v != int(v):
        raise BodyError(f'{path}: expected an integer, got {value!r}')
    if low is not None and (v < low or (low_open and v == low)):
        rel = '>' if low_open else '>='
        raise BodyError(f'{path}: expected {rel} {low:g}, got {value!r}')
    if high is not None and v > high:
        raise BodyError(f'{path}: expected <= {high:g}, got {value!r}')
    return v


def _physical(value: Any, path: str, quantity: str) -> float:
    """Return a number within the physical bounds of ``quantity`` (:data:`BOUNDS`)."""
    v = _number(value, path)
    _check_bounds(v, path, quantity)
    return v


def _check_bounds(v: float, path: str, quantity: str) -> None:
    low, high, unit, why = BOUNDS[quantity]
    if not low <= v <= high:
        u = f' {unit}' if unit else ''
        raise BodyError(f'{path}: expected {low:g}..{high:g}{u} ({why}), got {v:g}')


def _radius_or_axis(value: Any, path: str) -> float:
    """Return a radius that may be 0 (on the axis), otherwise within the radius bounds."""
    v = _number(value, path)
    if v != 0.0:
        _check_bounds(v, path, 'radius_m')
    return v


def _fraction(value: Any, path: str) -> float:
    return _physical(value, path, 'wetted_fraction')


def _choice(value: Any, choices: tuple[str, ...], path: str) -> str:
    if not isinstance(value, str) or value not in choices:
        raise BodyError(f'{path}: expected one of {"|".join(choices)}, got {_show(value)}')
    return value


def _mapping(value: Any, path: str, *, required: tuple[str, ...] = (),
             optional: tuple[str, ...] = ()) -> dict:
    if not isinstance(value, dict):
        raise BodyError(f'{path}: expected a mapping, got {type(value).__name__} '
                        f'{_show(value)}')
    for key in value:
        if key not in required and key not in optional:
            allowed = ', '.join(required + optional)
            raise BodyError(f'{path}.{key}: unknown key (allowed: {allowed})')
    for key in required:
        if key not in value:
            raise BodyError(f'{path}.{key}: missing required key')
    return value


def _tabulated(value: Any, path: str, quantity: str) -> Tabulated:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return Tabulated.constant(_physical(value, path, quantity))
    if not isinstance(value, list) or len(value) < 1:
        raise BodyError(f'{path}: expected a number or a list of [x, value] pairs, '
                        f'got {_show(value)}')
    if len(value) > MAX_POINTS:
        raise BodyError(f'{path}: {len(value)} points, expected at most {MAX_POINTS:,}')
    xs, vs = [], []
    for i, pair in enumerate(value):
        if not isinstance(pair, list) or len(pair) != 2:
            raise BodyError(f'{path}[{i}]: expected [x, value], got {_show(pair)}')
        xs.append(_physical(pair[0], f'{path}[{i}][0]', 'x_m'))
        vs.append(_physical(pair[1], f'{path}[{i}][1]', quantity))
    for i in range(1, len(xs)):
        if not xs[i] > xs[i - 1]:
            raise BodyError(f'{path}[{i}][0]: x must be strictly increasing, got {xs[i]!r} '
                            f'after {xs[i - 1]!r}')
    return Tabulated(np.array(xs), np.array(vs))


# --------------------------------------------------------------------------- geometry

def _segments(spec: list, x0: float, path: str) -> Meridian:
    if not isinstance(spec, list) or not spec:
        raise BodyError(f'{path}: expected a non-empty list of segments, got {_show(spec)}')
    segs: list = []
    x, r = x0, 0.0
    last = len(spec) - 1
    for i, item in enumerate(spec):
        p = f'{path}[{i}]'
        if not isinstance(item, dict) or 'type' not in item:
            raise BodyError(f'{p}: expected a mapping with a type, got {_show(item)}')
        kind = _choice(item['type'], SEGMENT_TYPES, f'{p}.type')
        if kind == 'flat_end':
            _mapping(item, p, required=('type',), optional=('radius_m',))
            if r == 0.0:
                if 'radius_m' not in item:
                    raise BodyError(f'{p}.radius_m: missing (a flat end on the axis needs it)')
                R = _physical(item['radius_m'], f'{p}.radius_m', 'radius_m')
                segs.append(LineSegment(x, 0.0, x, R))
                r = R
            else:
                if 'radius_m' in item:
                    _physical(item['radius_m'], f'{p}.radius_m', 'radius_m')
                segs.append(LineSegment(x, r, x, 0.0))
                r = 0.0
            continue
        if kind == 'cylinder':
            _mapping(item, p, required=('type', 'length_m', 'radius_m'))
            L = _physical(item['length_m'], f'{p}.length_m', 'length_m')
            R = _physical(item['radius_m'], f'{p}.radius_m', 'radius_m')
            if abs(R - r) > 1e-12 * max(R, 1.0):
                segs.append(LineSegment(x, r, x, R))
            segs.append(LineSegment(x, R, x + L, R))
            x, r = x + L, R
        elif kind == 'cone':
            _mapping(item, p, required=('type', 'length_m', 'radius_end_m'),
                     optional=('radius_start_m',))
            L = _physical(item['length_m'], f'{p}.length_m', 'length_m')
            r1 = _radius_or_axis(item['radius_end_m'], f'{p}.radius_end_m')
            if 'radius_start_m' in item:
                r0 = _radius_or_axis(item['radius_start_m'], f'{p}.radius_start_m')
                if abs(r0 - r) > 1e-12 * max(r0, 1.0):
                    segs.append(LineSegment(x, r, x, r0))
                r = r0
            if r == 0.0 and r1 == 0.0:
                raise BodyError(f'{p}: a cone from the axis to the axis has no surface')
            segs.append(LineSegment(x, r, x + L, r1))
            x, r = x + L, r1
        else:  # caps
            if kind == 'hemispherical_cap':
                _mapping(item, p, required=('type', 'radius_m'))
                R = _physical(item['radius_m'], f'{p}.radius_m', 'radius_m')
                L = R
            else:
                _mapping(item, p, required=('type', 'length_m', 'radius_m'))
                L = _physical(item['length_m'], f'{p}.length_m', 'length_m')
                R = _physical(item['radius_m'], f'{p}.radius_m', 'radius_m')
            if r == 0.0 and i != last:
                # tail cap: from the axis up to radius R
                segs.append(EllipseArc(x + L, L, R, math.pi, math.pi / 2))
                x, r = x + L, R
            else:
                if abs(R - r) > 1e-9 * max(R, 1.0):
                    raise BodyError(f'{p}.radius_m: a nose cap must match the radius before '
                                    f'it ({r:g} m), got {R!r}')
                segs.append(EllipseArc(x, L, R, math.pi / 2, 0.0))
                x, r = x + L, 0.0
    if r != 0.0:
        segs.append(LineSegment(x, r, x, 0.0))
    if x - x0 <= 0.0:
        raise BodyError(f'{path}: zero length body')
    try:
        return Meridian(tuple(segs))
    except ValueError as exc:
        raise BodyError(f'{path}: {exc}') from None


def _points(spec: list, path: str) -> Meridian:
    if not isinstance(spec, list) or len(spec) < 2:
        raise BodyError(f'{path}: expected at least two [x, r] points, got {_show(spec)}')
    if len(spec) > MAX_POINTS:
        raise BodyError(f'{path}: {len(spec):,} points, expected at most {MAX_POINTS:,}')
    pts = []
    for i, pair in enumerate(spec):
        if not isinstance(pair, list) or len(pair) != 2:
            raise BodyError(f'{path}[{i}]: expected [x, r], got {_show(pair)}')
        xv = _physical(pair[0], f'{path}[{i}][0]', 'x_m')
        rv = _number(pair[1], f'{path}[{i}][1]', low=0.0, high=BOUNDS['radius_m'][1])
        pts.append((xv, rv))
    # radii below 1e-9 of the largest are on the axis (a CAD export's 1e-17 at the tip)
    r_axis = 1e-9 * max(r for _, r in pts)
    pts = [(x, 0.0 if r <= r_axis else r) for x, r in pts]
    for i in range(1, len(pts)):
        (xa, ra), (xb, rb) = pts[i - 1], pts[i]
        if xb < xa:
            raise BodyError(f'{path}[{i}][0]: x must not decrease (tail to nose), '
                            f'got {xb!r} after {xa!r}')
        if xb == xa and rb == ra:
            raise BodyError(f'{path}[{i}]: repeated point {list(pts[i])!r}')
    if pts[-1][0] - pts[0][0] <= 0.0:
        raise BodyError(f'{path}: zero length body (all x equal {pts[0][0]!r})')
    if pts[0][1] > 0.0:
        pts.insert(0, (pts[0][0], 0.0))
    if pts[-1][1] > 0.0:
        pts.append((pts[-1][0], 0.0))
    try:
        return Meridian.from_points(np.array(pts))
    except ValueError as exc:
        raise BodyError(f'{path}: {exc}') from None


# --------------------------------------------------------------------------- structure

def _structure(spec: Any, path: str) -> StructureSpec:
    s = _mapping(spec, path, required=('mass_per_length_kg_m',),
                 optional=('model', 'youngs_modulus_pa', 'poisson_ratio', 'shear_modulus_pa',
                           'wall_thickness_m', 'section', 'shear_coefficient', 'lumped_masses'))
    model = _choice(s.get('model', 'euler'), BEAM_MODELS, f'{path}.model')
    E = (_physical(s['youngs_modulus_pa'], f'{path}.youngs_modulus_pa', 'youngs_modulus_pa')
         if 'youngs_modulus_pa' in s else None)
    if 'poisson_ratio' in s and 'shear_modulus_pa' in s:
        raise BodyError(f'{path}: give poisson_ratio or shear_modulus_pa, not both')
    G = None
    if 'poisson_ratio' in s:
        nu = _number(s['poisson_ratio'], f'{path}.poisson_ratio', low=-1.0, high=0.5,
                     low_open=True)
        if E is None:
            raise BodyError(f'{path}.poisson_ratio: needs youngs_modulus_pa')
        G = E / (2.0 * (1.0 + nu))
        _check_bounds(G, f'{path}.poisson_ratio (G = E/2(1+nu))', 'shear_modulus_pa')
    elif 'shear_modulus_pa' in s:
        G = _physical(s['shear_modulus_pa'], f'{path}.shear_modulus_pa', 'shear_modulus_pa')
    wall = section = None
    if 'wall_thickness_m' in s and 'section' in s:
        raise BodyError(f'{path}: give wall_thickness_m or section, not both')
    if 'wall_thickness_m' in s:
        wall = _tabulated(s['wall_thickness_m'], f'{path}.wall_thickness_m', 'wall_thickness_m')
        if E is None or G is None:
            raise BodyError(f'{path}.wall_thickness_m: needs youngs_modulus_pa and '
                            f'poisson_ratio (or shear_modulus_pa)')
    elif 'section' in s:
        sec = _mapping(s['section'], f'{path}.section', required=('EI_Nm2', 'EA_N'),
                       optional=('GA_N', 'GJ_Nm2'))
        section = {k: _tabulated(v, f'{path}.section.{k}', k) for k, v in sec.items()}
        if 'GJ_Nm2' not in section:
            raise BodyError(f'{path}.section.GJ_Nm2: missing required key')
        if model == 'timoshenko' and 'GA_N' not in section:
            raise BodyError(f'{path}.section.GA_N: missing (the timoshenko model needs it)')
    else:
        raise BodyError(f'{path}: give wall_thickness_m or section')
    kappa = (_physical(s['shear_coefficient'], f'{path}.shear_coefficient', 'shear_coefficient')
             if 'shear_coefficient' in s else None)
    mass = _tabulated(s['mass_per_length_kg_m'], f'{path}.mass_per_length_kg_m',
                      'mass_per_length_kg_m')
    lumped = []
    lm = s.get('lumped_masses', [])
    if not isinstance(lm, list):
        raise BodyError(f'{path}.lumped_masses: expected a list, got {_show(lm)}')
    if len(lm) > MAX_LUMPED:
        raise BodyError(f'{path}.lumped_masses: {len(lm)} entries, expected at most '
                        f'{MAX_LUMPED:,}')
    for i, item in enumerate(lm):
        p = f'{path}.lumped_masses[{i}]'
        _mapping(item, p, required=('x_m', 'mass_kg'))
        lumped.append(LumpedMassSpec(_physical(item['x_m'], f'{p}.x_m', 'x_m'),
                                     _physical(item['mass_kg'], f'{p}.mass_kg', 'mass_kg')))
    return StructureSpec(model=model, youngs_modulus_pa=E, shear_modulus_pa=G,
                         wall_thickness_m=wall, section=section, shear_coefficient=kappa,
                         mass_per_length_kg_m=mass, lumped_masses=tuple(lumped))


# --------------------------------------------------------------------------- top level

def parse_body(text: str, *, source: str = 'body') -> Body:
    """Parse and validate a body description given as YAML text."""
    try:
        doc = safe_load(text)
    except yaml.YAMLError as exc:
        raise BodyError(f'{source}: malformed YAML{describe(exc)}') from None
    if doc is None:
        raise BodyError(f'{source}: empty file')
    top = _mapping(doc, source, required=('fluid', 'geometry'),
                   optional=('name', 'structure', 'immersion', 'mesh'))
    name = top.get('name', 'body')
    if not isinstance(name, str):
        raise BodyError(f'{source}.name: expected a string, got {_show(name)}')
    if len(name) > MAX_NAME or not name.isprintable():
        raise BodyError(f'{source}.name: expected at most {MAX_NAME} printable characters, '
                        f'got {_show(name)} ({len(name)} characters)')
    fluid = _mapping(top['fluid'], f'{source}.fluid', required=('density_kg_m3',))
    rho = _physical(fluid['density_kg_m3'], f'{source}.fluid.density_kg_m3', 'density_kg_m3')
    geo = _mapping(top['geometry'], f'{source}.geometry', optional=('x_tail_m', 'segments',
                                                                    'points'))
    if ('segments' in geo) == ('points' in geo):
        raise BodyError(f'{source}.geometry: give exactly one of segments or points')
    if 'segments' in geo:
        x0 = _physical(geo.get('x_tail_m', 0.0), f'{source}.geometry.x_tail_m', 'x_m')
        meridian = _segments(geo['segments'], x0, f'{source}.geometry.segments')
    else:
        if 'x_tail_m' in geo:
            raise BodyError(f'{source}.geometry.x_tail_m: not used with points')
        meridian = _points(geo['points'], f'{source}.geometry.points')
    _check_bounds(meridian.length, f'{source}.geometry: body length', 'length_m')
    structure = (_structure(top['structure'], f'{source}.structure')
                 if top.get('structure') is not None else None)
    if structure is not None:
        for i, lm in enumerate(structure.lumped_masses):
            if not meridian.x_tail <= lm.x_m <= meridian.x_nose:
                raise BodyError(f'{source}.structure.lumped_masses[{i}].x_m: expected within '
                                f'[{meridian.x_tail:g}, {meridian.x_nose:g}], got {lm.x_m!r}')
    imm = _mapping(top.get('immersion', {}) or {}, f'{source}.immersion',
                   optional=('wetted_fraction', 'free_surface'))
    frac = _fraction(imm.get('wetted_fraction', 1.0), f'{source}.immersion.wetted_fraction')
    fs = _choice(imm.get('free_surface', 'none'), FREE_SURFACE,
                 f'{source}.immersion.free_surface')
    mesh = _mapping(top.get('mesh', {}) or {}, f'{source}.mesh', optional=('elements', 'panels'))
    n_el = int(_number(mesh.get('elements', 48), f'{source}.mesh.elements', low=4, high=2000,
                       integer=True))
    n_pan = int(_number(mesh.get('panels', 320), f'{source}.mesh.panels', low=16, high=8000,
                        integer=True))
    return Body(name=name, meridian=meridian, density_kg_m3=rho, structure=structure,
                wetted_fraction=frac, free_surface=fs, elements=n_el, panels=n_pan,
                source_text=text)


def load_body(path: str | Path) -> Body:
    """Read and validate a body file; every problem is a one-line :class:`BodyError`."""
    return parse_body(read_text(path, 'body', BodyError), source=Path(path).name)

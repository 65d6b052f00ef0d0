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
      # myring: {nose_length_m: a, midbody_length_m: b, tail_length_m: c, diameter_m: d,
      #          nose_exponent: 2, tail_angle_deg: 25, nose_offset_m: 0, tail_offset_m: 0}
    structure:                             # optional: without it only added mass is computed
      model: timoshenko                    # euler | timoshenko (default euler, as the paper)
      youngs_modulus_pa: 9.8e9
      poisson_ratio: 0.3                   # or shear_modulus_pa
      wall_thickness_m: 0.005              # thin-walled tube; or `section:`
                                           #   {EI_Nm2, EA_N, GA_N, GJ_Nm2}
      shear_coefficient: 0.5               # optional; default Cowper's thin-ring value
      mass_per_length_kg_m: 50.0           # number or [[x, m], ...] (piecewise linear)
      lumped_masses: [{x_m: 0.5, mass_kg: 20.0}]    # optional z_m: offset below/above the
                                           #   axis (body z up), e.g. ballast; |z_m| <= r(x_m)
    immersion:
      wetted_fraction: 1.0                 # 1 = fully submerged; measured from the tail
      free_surface: none                   # none | phi_zero
    mesh:                                  # optional
      elements: 48
      panels: 320
    hydrodynamics:                         # optional; every value defaults from the geometry
      reference_speed_m_s: 2.0             # speed of the Reynolds number of the defaults
      kinematic_viscosity_m2_s: 1.0e-6
      axial_cd: 0.19                       # axial drag on axial_area_m2 (default frontal)
      axial_area_m2: 0.196
      crossflow_cdc: 0.76                  # sectional cross-flow drag; number or [[x, cdc]]
      hull_lift_coefficient: 2.0           # per rad, on hull_lift_area_m2 at hull_lift_x_m
      hull_lift_area_m2: 0.196
      hull_lift_x_m: 0.0
      fins:
        - {name: upper, x_m: 0.15, roll_deg: 90, area_m2: 0.05, aspect_ratio: 1.5}
          # also span_m, lift_slope_per_rad, stall_deg, cd0, efficiency

The defaults of ``hydrodynamics:`` and their sources are in :mod:`...core.loads.hydro_coefficients`
and :func:`.build.resolve_hydrodynamics`; x stations (fins, hull lift, tabulated C_dc)
are body x like the lumped masses.

Tabulated quantities (``[[x, value], ...]``) use body x (the geometry's x) and are linear
between points and constant beyond the ends. Every problem raises :class:`BodyError` with a
one-line message naming the key path and the value.

Physical bounds (:data:`BOUNDS`) are checked before anything is solved: a value outside
them is not a body this model describes (or it overflows the solve), e.g. a fluid density
outside 0.1..25,000 kg/m3 or a mass per length outside 1e-6..1e6 kg/m. A ``points:``
meridian holds 2 to 100,000 points; it is cut at its corners (turns above 20 degrees, points
on the axis) into smooth runs, each panelled by arc length, so the panel count does not
depend on how densely the curve is tabulated
(:meth:`~...core.modal.geometry.Meridian.from_points`).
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

from .yaml_load import describe, read_text, safe_load
from ..errors import BodyError
from ...core.modal.geometry import EllipseArc, LineSegment, Meridian, MyringProfile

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
    'speed_m_s': (1e-3, 100.0, 'm/s', 'a drift of 1 mm/s to a supercavitating 100 m/s'),
    'kinematic_viscosity_m2_s': (1e-7, 1e-2, 'm2/s', 'liquid metal to a heavy oil'),
    'drag_coefficient': (0.0, 10.0, '', 'no body has a drag coefficient above 10'),
    'lift_coefficient': (0.0, 20.0, '/rad', 'above 20 per rad nothing is a lifting surface'),
    'area_m2': (0.0, 1e6, 'm2', 'up to 1 km2'),
    'fin_area_m2': (1e-8, 1e6, 'm2', '0.01 mm2 to 1 km2'),
    'aspect_ratio': (0.05, 50.0, '', 'a strake to a glider wing'),
    'roll_deg': (-360.0, 360.0, 'deg', 'one turn either way'),
    'stall_deg': (0.5, 89.0, 'deg', 'a stall angle in (0, 90) degrees'),
    'efficiency': (0.05, 1.0, '', 'span efficiency e in (0, 1]'),
    'nose_exponent': (1.0, 10.0, '', 'Myring nose shape exponent, 2 = ellipse'),
    'tail_angle_deg': (0.0, 80.0, 'deg', 'Myring tail half-angle'),
    'offset_m': (0.0, 2e4, 'm', 'a truncation of the Myring nose or tail'),
}
MAX_POINTS = 100_000        # tabulated meridian or property points
MAX_LUMPED = 10_000         # lumped masses
MAX_NAME = 100              # characters of the body name
MAX_FINS = 64               # fins of one hull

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
    """A point mass at body x, optionally off the axis by z (body z up)."""

    x_m: float
    mass_kg: float
    z_m: float = 0.0


@dataclass(frozen=True)
class FinSpec:
    """One fin as given (None: defaulted when resolved)."""

    name: str
    x_m: float
    roll_deg: float
    area_m2: float
    span_m: float | None = None
    aspect_ratio: float | None = None
    lift_slope_per_rad: float | None = None
    stall_deg: float | None = None
    cd0: float | None = None
    efficiency: float | None = None


@dataclass(frozen=True)
class HydrodynamicsSpec:
    """The ``hydrodynamics:`` section as given (None: defaulted from the geometry)."""

    reference_speed_m_s: float | None = None
    kinematic_viscosity_m2_s: float | None = None
    axial_cd: float | None = None
    axial_area_m2: float | None = None
    crossflow_cdc: Tabulated | None = None
    hull_lift_coefficient: float | None = None
    hull_lift_area_m2: float | None = None
    hull_lift_x_m: float | None = None
    fins: tuple[FinSpec, ...] = ()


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
    hydrodynamics: HydrodynamicsSpec | None = None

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
            allowed = ', '.join(dict.fromkeys(required + optional))   # each key once, in order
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


def _myring(spec: Any, x0: float, path: str) -> Meridian:
    m = _mapping(spec, path, required=('nose_length_m', 'midbody_length_m', 'tail_length_m',
                                       'diameter_m'),
                 optional=('nose_exponent', 'tail_angle_deg', 'nose_offset_m', 'tail_offset_m'))
    a = _physical(m['nose_length_m'], f'{path}.nose_length_m', 'length_m')
    b = _number(m['midbody_length_m'], f'{path}.midbody_length_m', low=0.0,
                high=BOUNDS['length_m'][1])
    c = _physical(m['tail_length_m'], f'{path}.tail_length_m', 'length_m')
    d = _physical(m['diameter_m'], f'{path}.diameter_m', 'radius_m')
    n = _physical(m.get('nose_exponent', 2.0), f'{path}.nose_exponent', 'nose_exponent')
    th = _physical(m.get('tail_angle_deg', 0.0), f'{path}.tail_angle_deg', 'tail_angle_deg')
    ao = _physical(m.get('nose_offset_m', 0.0), f'{path}.nose_offset_m', 'offset_m')
    co = _physical(m.get('tail_offset_m', 0.0), f'{path}.tail_offset_m', 'offset_m')
    if ao >= a:
        raise BodyError(f'{path}.nose_offset_m: expected below nose_length_m ({a:g} m), '
                        f'got {ao!r}')
    if co >= c:
        raise BodyError(f'{path}.tail_offset_m: expected below tail_length_m ({c:g} m), '
                        f'got {co!r}')
    try:
        prof = MyringProfile(a=a, b=b, c=c, d=d, n=n, theta=math.radians(th), a_offset=ao,
                             c_offset=co)
        return Meridian.myring(prof, x_tail=x0)
    except ValueError as exc:
        raise BodyError(f'{path}: {exc}') from None


# --------------------------------------------------------------------------- hydrodynamics

_HYDRO_KEYS = ('reference_speed_m_s', 'kinematic_viscosity_m2_s', 'axial_cd', 'axial_area_m2',
               'crossflow_cdc', 'hull_lift_coefficient', 'hull_lift_area_m2', 'hull_lift_x_m',
               'fins')
_FIN_KEYS = ('name', 'x_m', 'roll_deg', 'area_m2', 'span_m', 'aspect_ratio',
             'lift_slope_per_rad', 'stall_deg', 'cd0', 'efficiency')


def _in_hull(x: float, mer: Meridian, path: str) -> float:
    if not mer.x_tail <= x <= mer.x_nose:
        raise BodyError(f'{path}: expected within the hull [{mer.x_tail:g}, {mer.x_nose:g}] m '
                        f'(body x), got {x!r}')
    return x


def _overlaps_hull(table: Tabulated, mer: Meridian, path: str) -> None:
    """
    Refuse a table along x whose stations miss the hull.

    Between and beyond its stations a table holds its end values, so a table wholly fore or
    aft of the hull would give the whole hull one end value, not the distribution it states.
    """
    lo, hi = float(table.x[0]), float(table.x[-1])
    if hi < mer.x_tail or lo > mer.x_nose:
        raise BodyError(f'{path}: stations x = {lo:g}..{hi:g} m lie outside the hull '
                        f'[{mer.x_tail:g}, {mer.x_nose:g}] m (body x); expected a table '
                        f'overlapping it')


def _hydrodynamics(spec: Any, mer: Meridian, path: str) -> HydrodynamicsSpec:
    h = _mapping(spec if spec is not None else {}, path, optional=_HYDRO_KEYS)

    def opt(key, quantity):
        return _physical(h[key], f'{path}.{key}', quantity) if key in h else None

    kw = {
        'reference_speed_m_s': opt('reference_speed_m_s', 'speed_m_s'),
        'kinematic_viscosity_m2_s': opt('kinematic_viscosity_m2_s', 'kinematic_viscosity_m2_s'),
        'axial_cd': opt('axial_cd', 'drag_coefficient'),
        'axial_area_m2': opt('axial_area_m2', 'area_m2'),
        'hull_lift_coefficient': opt('hull_lift_coefficient', 'lift_coefficient'),
        'hull_lift_area_m2': opt('hull_lift_area_m2', 'area_m2'),
    }
    if 'crossflow_cdc' in h:
        key = f'{path}.crossflow_cdc'
        kw['crossflow_cdc'] = _tabulated(h['crossflow_cdc'], key, 'drag_coefficient')
        if isinstance(h['crossflow_cdc'], list):
            _overlaps_hull(kw['crossflow_cdc'], mer, key)
    if 'hull_lift_x_m' in h:
        kw['hull_lift_x_m'] = _in_hull(_physical(h['hull_lift_x_m'], f'{path}.hull_lift_x_m',
                                                 'x_m'), mer, f'{path}.hull_lift_x_m')
    fins = h.get('fins', [])
    if not isinstance(fins, list):
        raise BodyError(f'{path}.fins: expected a list, got {_show(fins)}')
    if len(fins) > MAX_FINS:
        raise BodyError(f'{path}.fins: {len(fins)} fins, expected at most {MAX_FINS}')
    out, names = [], set()
    for i, item in enumerate(fins):
        p = f'{path}.fins[{i}]'
        f = _mapping(item, p, required=('x_m', 'roll_deg', 'area_m2'), optional=_FIN_KEYS)
        name = f.get('name', f'fin{i}')
        if not isinstance(name, str) or not name or len(name) > MAX_NAME or \
                not name.isprintable():
            raise BodyError(f'{p}.name: expected a printable name of 1..{MAX_NAME} characters, '
                            f'got {_show(name)}')
        if name in names:
            raise BodyError(f'{p}.name: {name!r} repeats an earlier fin')
        names.add(name)
        if 'span_m' in f and 'aspect_ratio' in f:
            raise BodyError(f'{p}: give span_m or aspect_ratio, not both')

        def fopt(key, quantity):
            return _physical(f[key], f'{p}.{key}', quantity) if key in f else None

        out.append(FinSpec(
            name=name,
            x_m=_in_hull(_physical(f['x_m'], f'{p}.x_m', 'x_m'), mer, f'{p}.x_m'),
            roll_deg=_physical(f['roll_deg'], f'{p}.roll_deg', 'roll_deg'),
            area_m2=_physical(f['area_m2'], f'{p}.area_m2', 'fin_area_m2'),
            span_m=fopt('span_m', 'length_m'), aspect_ratio=fopt('aspect_ratio', 'aspect_ratio'),
            lift_slope_per_rad=fopt('lift_slope_per_rad', 'lift_coefficient'),
            stall_deg=fopt('stall_deg', 'stall_deg'), cd0=fopt('cd0', 'drag_coefficient'),
            efficiency=fopt('efficiency', 'efficiency')))
    return HydrodynamicsSpec(fins=tuple(out), **kw)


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
        _mapping(item, p, required=('x_m', 'mass_kg'), optional=('z_m',))
        z = _number(item['z_m'], f'{p}.z_m') if 'z_m' in item else 0.0
        lumped.append(LumpedMassSpec(_physical(item['x_m'], f'{p}.x_m', 'x_m'),
                                     _physical(item['mass_kg'], f'{p}.mass_kg', 'mass_kg'),
                                     z))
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
                   optional=('name', 'structure', 'immersion', 'mesh', 'hydrodynamics'))
    name = top.get('name', 'body')
    if not isinstance(name, str):
        raise BodyError(f'{source}.name: expected a string, got {_show(name)}')
    if len(name) > MAX_NAME or not name.isprintable():
        raise BodyError(f'{source}.name: expected at most {MAX_NAME} printable characters, '
                        f'got {_show(name)} ({len(name)} characters)')
    fluid = _mapping(top['fluid'], f'{source}.fluid', required=('density_kg_m3',))
    rho = _physical(fluid['density_kg_m3'], f'{source}.fluid.density_kg_m3', 'density_kg_m3')
    geo = _mapping(top['geometry'], f'{source}.geometry', optional=('x_tail_m', 'segments',
                                                                    'points', 'myring'))
    if sum(k in geo for k in ('segments', 'points', 'myring')) != 1:
        raise BodyError(f'{source}.geometry: give exactly one of segments, points or myring')
    if 'segments' in geo or 'myring' in geo:
        x0 = _physical(geo.get('x_tail_m', 0.0), f'{source}.geometry.x_tail_m', 'x_m')
        meridian = (_segments(geo['segments'], x0, f'{source}.geometry.segments')
                    if 'segments' in geo else
                    _myring(geo['myring'], x0, f'{source}.geometry.myring'))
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
            r = float(meridian.radius(lm.x_m))
            if abs(lm.z_m) > r:
                raise BodyError(f'{source}.structure.lumped_masses[{i}].z_m: expected within '
                                f'the hull radius at x = {lm.x_m:g} m (|z| <= {r:g} m), got '
                                f'{lm.z_m!r}')
    hydro = (_hydrodynamics(top['hydrodynamics'], meridian, f'{source}.hydrodynamics')
             if 'hydrodynamics' in top else None)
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
                source_text=text, hydrodynamics=hydro)


def load_body(path: str | Path) -> Body:
    """Read and validate a body file; every problem is a one-line :class:`BodyError`."""
    return parse_body(read_text(path, 'body', BodyError), source=Path(path).name)

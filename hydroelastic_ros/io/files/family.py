"""
Basis-family files: added mass over the wetted fraction of an axial crossing (§3, §4.3).

Schema ``hydroelastic_basis_family/1``; an ``.npz`` without pickled objects, saved
atomically, loaded with ``allow_pickle=False`` and validated like a single basis
(:mod:`.basis`). :func:`load_family` refuses a single basis and
:func:`~.basis.load_basis` refuses a family, each with one line.

The body crosses the free surface along its axis, tail wetted; the file holds one
free-surface condition (``free_surface``). Frames as in a basis: stations in the body frame
``base_link`` (origin at the structural centre of mass, x toward the nose);
``x_origin_in_body_file_m`` maps back to the body file. n nodes, n_s fractions, n_q = 6 + n_d
coordinates, k wet modes.

Fixed generalized coordinates (independent of s): the FE displacement is u = Φ q with

``coordinate_shapes`` (6n, n_q)
    Φ = [T, Φ_d]: the six rigid shapes about the origin (surge, sway, heave, roll, pitch,
    yaw; unit translation in m, unit small rotation in rad), then the dry elastic modes,
    φᵀMφ = 1. ``coordinate_names`` / ``coordinate_kind`` (n_q,) name them
    (``rigid_heave``, ``bend_z_1``, …; kind ``rigid`` or the mode kind); ``dry_freq_hz``
    (n_d,) are the dry frequencies of the elastic columns.
``stiffness_q``, ``mass_q`` (n_q, n_q)
    ΦᵀKΦ = diag(0, ω_d²) and ΦᵀMΦ = diag(M_RB, I), to round-off.

Per fraction (leading axis n_s, ``wetted_fraction`` strictly increasing in [0, 1]):

``added_mass_q`` (n_s, n_q, n_q)
    ΦᵀA(s)Φ, symmetric positive semidefinite; its rigid block equals
    ``rigid_added_mass`` (n_s, 6, 6), the 6×6 about the origin. Both are zero at s = 0.
``wet_freq_hz`` (n_s, k), ``wet_names`` / ``wet_kind`` (k,)
    The wet elastic modes of (K_q, M_q + A_q(s)), numbered by frequency within their kind.
``wet_shapes_q`` (n_s, n_q, k)
    Their coordinates y, yᵀ(M_q + A_q)y = 1, sign such that the largest elastic coordinate is
    positive (shapes can veer with s: interpolate the matrices, not these).
``wet_ca`` (n_s, k), ``wet_added_mass_kg`` (n_s, k)
    C_a and ψᵀAψ of each mode with ψ = Φy scaled to unit maximum displacement, as in a
    basis; C_a is 0 at s = 0, where the added mass is zero (the ratio to the displaced
    fluid is 0/0 there and has no finite limit in general: :mod:`...core.modal.family`).
``x_waterline_m`` (n_s,)
    Where the free surface crosses the axis: x_tail + s L (at s = 1 under ``none`` the body
    is fully submerged in unbounded fluid, the paper's Case A; under ``phi_zero`` its nose
    touches the surface).
``wetted_volume_m3``, ``displaced_mass_kg`` (n_s,), ``centre_of_buoyancy_m`` (n_s, 3)
    Of the wetted part (the centre is the tail station at s = 0).
``displaced_line_density`` (n_s, n − 1)
    Wetted ρπr² per element (kg/m).
``added_mass_convergence`` (n_s,)
    Relative change of the rigid added-mass diagonal between N and N/2 panels (0 at s = 0).

Constant: ``nodes_x``, ``beam_model``, ``beam_props``, ``mass_matrix`` (the FE M),
``damping_ratio`` (k,), ``mass_kg``, ``inertia_kgm2`` (about the centre of gravity),
``centre_of_gravity_m``, ``density_kg_m3``, ``x_tail_m``, ``x_nose_m``,
``x_origin_in_body_file_m``, ``free_surface``, ``provenance`` (JSON), and the resolved hull
hydrodynamics at full immersion (``hydro_strips``, ``hydro_json``) when the body has them.

:meth:`Family.at` interpolates linearly in s: a convex combination of positive semidefinite
matrices stays so, and the result is continuous in s.
"""
from __future__ import annotations

from dataclasses import dataclass
import json
from pathlib import Path

import numpy as np

from .basis import (_get, _hydrodynamics, _in_range, _num, _str, _symmetric_psd, atomic_write,
                    beam_arrays, DEFAULT_DAMPING_RATIO, DENSITY_RANGE, FAMILY_SCHEMA,
                    FREQ_RANGE_HZ, hydro_arrays, load_npz, MASS_RANGE_KG, PROP_FIELDS,
                    SCHEMAS as BASIS_SCHEMAS)
from ..errors import BasisError
from ... import __version__
from ...core.loads.hydrodynamics import HullHydrodynamics
from ...core.modal.beam import BeamProperties
from ...core.modal.dofs import rigid_shapes

SCHEMA = FAMILY_SCHEMA
#: Smallest positive wetted fraction (the body file's lower bound); only 0 lies below it.
MIN_WETTED_FRACTION = 0.01


@dataclass(frozen=True)
class Family:
    """A loaded, validated basis family (module docstring for every array)."""

    nodes_x: np.ndarray
    beam_model: str
    props: BeamProperties
    mass_matrix: np.ndarray
    coordinate_shapes: np.ndarray
    coordinate_names: np.ndarray
    coordinate_kind: np.ndarray
    dry_freq_hz: np.ndarray
    stiffness_q: np.ndarray
    mass_q: np.ndarray
    wetted_fraction: np.ndarray
    added_mass_q: np.ndarray
    rigid_added_mass: np.ndarray
    wet_freq_hz: np.ndarray
    wet_names: np.ndarray
    wet_kind: np.ndarray
    wet_shapes_q: np.ndarray
    wet_ca: np.ndarray
    wet_added_mass_kg: np.ndarray
    damping_ratio: np.ndarray
    x_waterline_m: np.ndarray
    wetted_volume_m3: np.ndarray
    displaced_mass_kg: np.ndarray
    centre_of_buoyancy_m: np.ndarray
    displaced_line_density: np.ndarray
    added_mass_convergence: np.ndarray
    mass_kg: float
    inertia_kgm2: np.ndarray
    centre_of_gravity_m: np.ndarray
    density_kg_m3: float
    x_tail_m: float
    x_nose_m: float
    x_origin_in_body_file_m: float
    free_surface: str
    provenance: dict
    sha256: str = ''
    hydrodynamics: HullHydrodynamics | None = None

    @property
    def n_fractions(self) -> int:
        return int(self.wetted_fraction.size)

    @property
    def length_m(self) -> float:
        return self.x_nose_m - self.x_tail_m

    @property
    def identity(self) -> str:
        """Short identity for diagnostics: body name, fractions, free surface, content hash."""
        name = self.provenance.get('body_name', 'body')
        return (f'{name} family s=0..1 ({self.n_fractions}) {self.free_surface} '
                f'#{self.sha256[:12]}')

    @property
    def n_coordinates(self) -> int:
        return int(self.coordinate_names.size)

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """
        Return (A_q(s), rigid 6×6) linearly interpolated between the stored fractions.

        Raises
        ------
        BasisError
            ``s`` outside the family's range (see :func:`require_range`).

        """
        require_range(self, s, s)
        f = self.wetted_fraction
        j = int(np.clip(np.searchsorted(f, s, side='right') - 1, 0, f.size - 2))
        t = (s - f[j]) / (f[j + 1] - f[j])
        return ((1 - t) * self.added_mass_q[j] + t * self.added_mass_q[j + 1],
                (1 - t) * self.rigid_added_mass[j] + t * self.rigid_added_mass[j + 1])


def require_range(family: Family, s_low: float, s_high: float, what: str = 'the run') -> None:
    """Refuse, with one line, a range of wetted fractions the family does not cover."""
    f = family.wetted_fraction
    if not (np.isfinite(s_low) and np.isfinite(s_high)) or s_low < f[0] or s_high > f[-1]:
        raise BasisError(f'{what} needs wetted fractions {s_low:g}..{s_high:g}; the family '
                         f'covers {f[0]:g}..{f[-1]:g}')


def check_fractions(values, *, name: str = '--wetted-fractions') -> np.ndarray:
    """
    Return ``values`` as a crossing family's fractions, or raise one line.

    They must be at least two, strictly increasing, start at 0 (out of the water) and end at 1
    (fully wetted), and none may lie strictly between 0 and :data:`MIN_WETTED_FRACTION`.
    """
    s = np.asarray(values, dtype=float)
    if s.ndim != 1 or s.size < 2:
        raise BasisError(f'{name}: a family needs at least 2 fractions, got {s.size}')
    if not np.all(np.isfinite(s)):
        raise BasisError(f'{name}: fractions must be finite numbers')
    bad = np.nonzero(np.diff(s) <= 0)[0]
    if bad.size:
        j = int(bad[0])
        raise BasisError(f'{name}: fractions must increase strictly, got {s[j]:g} then '
                         f'{s[j + 1]:g}')
    if s[0] < 0 or s[-1] > 1:
        v = s[0] if s[0] < 0 else s[-1]
        raise BasisError(f'{name}: fractions must lie in [0, 1], got {v:g}')
    if s[0] != 0 or s[-1] != 1:
        raise BasisError(f'{name}: a crossing family must start at 0 and end at 1, got '
                         f'{s[0]:g}..{s[-1]:g}')
    small = s[(s > 0) & (s < MIN_WETTED_FRACTION)]
    if small.size:
        raise BasisError(f'{name}: fraction {small[0]:g} is below the {MIN_WETTED_FRACTION:g} '
                         f'a wetted part needs (only 0, out of the water, lies below it)')
    return s


def parse_fractions(text: str, *, name: str = '--wetted-fractions') -> np.ndarray:
    """
    Parse ``a:b:n`` (n evenly spaced values from a to b) or a comma list, then check it.

    Values are rounded to 12 decimals, so ``0:1:21`` holds 0.5 exactly. Raises one-line
    :class:`BasisError` on a malformed list and on anything :func:`check_fractions` refuses.
    """
    t = str(text).strip()
    try:
        if ':' in t:
            parts = t.split(':')
            if len(parts) != 3:
                raise ValueError
            a, b = float(parts[0]), float(parts[1])
            if not parts[2].strip().isdigit():
                raise ValueError
            n = int(parts[2])
            if not 2 <= n <= 1001:
                raise BasisError(f'{name}: a:b:n needs 2 <= n <= 1001, got {n}')
            values = np.linspace(a, b, n)
        else:
            items = t.split(',')
            if len(items) > 1001:
                raise BasisError(f'{name}: at most 1001 fractions, got {len(items)}')
            values = np.array([float(v) for v in items])
    except ValueError as exc:
        if isinstance(exc, BasisError):
            raise
        raise BasisError(f'{name}: expected a:b:n or a comma list of numbers, got '
                         f'{t[:40]!r}') from None
    return check_fractions(np.round(values, 12), name=name)


# ----------------------------------------------------------------------- save and load

_PER_FRACTION = ('added_mass_q', 'rigid_added_mass', 'wet_freq_hz', 'wet_shapes_q', 'wet_ca',
                 'wet_added_mass_kg', 'x_waterline_m', 'wetted_volume_m3', 'displaced_mass_kg',
                 'centre_of_buoyancy_m', 'displaced_line_density', 'added_mass_convergence')
_NUMERIC = ('nodes_x', 'mass_matrix', 'coordinate_shapes', 'dry_freq_hz', 'stiffness_q', 'mass_q',
            'wetted_fraction', 'damping_ratio', 'inertia_kgm2', 'centre_of_gravity_m')
_SCALARS = ('mass_kg', 'density_kg_m3', 'x_tail_m', 'x_nose_m', 'x_origin_in_body_file_m')
_TEXT = ('coordinate_names', 'coordinate_kind', 'wet_names', 'wet_kind')


def save_family(path: str | Path, family: Family) -> None:
    """Write ``family`` to ``path`` atomically, after :func:`check_family`."""
    p = Path(path)
    check_family(family, str(p))
    arrays = {'schema': np.array(SCHEMA),
              'provenance': np.array(json.dumps(family.provenance, sort_keys=True)),
              'beam_model': np.array(family.beam_model),
              'beam_props': np.vstack([getattr(family.props, f) for f in PROP_FIELDS]),
              'free_surface': np.array(family.free_surface)}
    for k in _PER_FRACTION + _NUMERIC:
        arrays[k] = np.asarray(getattr(family, k), dtype=float)
    for k in _SCALARS:
        arrays[k] = np.array(float(getattr(family, k)))
    for k in _TEXT:
        arrays[k] = np.asarray(getattr(family, k), dtype='U32')
    if family.hydrodynamics is not None:
        arrays.update(hydro_arrays(family.hydrodynamics))
    atomic_write(p, lambda fh: np.savez_compressed(fh, **arrays))


def load_family(path: str | Path) -> Family:
    """Load and validate a family file; any problem is a one-line :class:`BasisError`."""
    return load_npz(path, 'basis family file', _validate)


def _validate(data, p: str, sha: str) -> Family:
    schema = _str(data, 'schema', p)
    if schema in BASIS_SCHEMAS:
        raise BasisError(f'{p}: a single basis ({schema}), not a basis family ({SCHEMA}); '
                         f'load it with load_basis, or write a family with --wetted-fractions')
    if schema != SCHEMA:
        raise BasisError(f'{p}: schema {schema!r}, expected {SCHEMA!r}')
    prov, nodes, model, props = beam_arrays(data, p)
    n, ne = nodes.size, nodes.size - 1
    nd = 6 * n
    s = _num(data, 'wetted_fraction', p)
    if s.ndim != 1:
        raise BasisError(f'{p}: wetted_fraction must be 1-D')
    check_fractions(s, name=f'{p}: wetted_fraction')
    ns = s.size
    names = _get_text(data, 'coordinate_names', p)
    nq = names.size
    if nq < 7:
        raise BasisError(f'{p}: coordinate_names must hold the 6 rigid DOFs and at least one '
                         f'mode, got {nq}')
    wet_names = _get_text(data, 'wet_names', p)
    k = wet_names.size
    fs = _str(data, 'free_surface', p)
    if fs not in ('none', 'phi_zero'):
        raise BasisError(f'{p}: free_surface {fs!r}, expected none|phi_zero')
    fam = Family(
        nodes_x=nodes, beam_model=model, props=props,
        mass_matrix=_num(data, 'mass_matrix', p, (nd, nd)),
        coordinate_shapes=_num(data, 'coordinate_shapes', p, (nd, nq)),
        coordinate_names=names, coordinate_kind=_str(data, 'coordinate_kind', p, (nq,)),
        dry_freq_hz=_num(data, 'dry_freq_hz', p, (nq - 6,)),
        stiffness_q=_num(data, 'stiffness_q', p, (nq, nq)),
        mass_q=_num(data, 'mass_q', p, (nq, nq)), wetted_fraction=s,
        added_mass_q=_num(data, 'added_mass_q', p, (ns, nq, nq)),
        rigid_added_mass=_num(data, 'rigid_added_mass', p, (ns, 6, 6)),
        wet_freq_hz=_num(data, 'wet_freq_hz', p, (ns, k)), wet_names=wet_names,
        wet_kind=_str(data, 'wet_kind', p, (k,)),
        wet_shapes_q=_num(data, 'wet_shapes_q', p, (ns, nq, k)),
        wet_ca=_wet_ca(data, p, (ns, k), s),
        wet_added_mass_kg=_num(data, 'wet_added_mass_kg', p, (ns, k)),
        damping_ratio=_num(data, 'damping_ratio', p, (k,)),
        x_waterline_m=_num(data, 'x_waterline_m', p, (ns,)),
        wetted_volume_m3=_num(data, 'wetted_volume_m3', p, (ns,)),
        displaced_mass_kg=_num(data, 'displaced_mass_kg', p, (ns,)),
        centre_of_buoyancy_m=_num(data, 'centre_of_buoyancy_m', p, (ns, 3)),
        displaced_line_density=_num(data, 'displaced_line_density', p, (ns, ne)),
        added_mass_convergence=_num(data, 'added_mass_convergence', p, (ns,)),
        mass_kg=float(_num(data, 'mass_kg', p, (), positive=True)),
        inertia_kgm2=_num(data, 'inertia_kgm2', p, (3, 3)),
        centre_of_gravity_m=_num(data, 'centre_of_gravity_m', p, (3,)),
        density_kg_m3=float(_num(data, 'density_kg_m3', p, (), positive=True)),
        x_tail_m=float(_num(data, 'x_tail_m', p, ())),
        x_nose_m=float(_num(data, 'x_nose_m', p, ())),
        x_origin_in_body_file_m=float(_num(data, 'x_origin_in_body_file_m', p, ())),
        free_surface=fs, provenance=prov, sha256=sha, hydrodynamics=_hydrodynamics(data, p))
    check_family(fam, p)
    return fam


def _wet_ca(data, p, shape, s) -> np.ndarray:
    """
    Read ``wet_ca``; a family file of an earlier release has NaN (0/0) in its s = 0 row.

    Nothing is displaced at s = 0 and the family writes 0 there now, so that row, all NaN,
    is read as 0; any other non-finite value is refused as in every array.
    """
    raw = _get(data, 'wet_ca', p)
    dry = np.asarray(s) == 0.0
    if raw.dtype.kind == 'f' and raw.shape == shape and dry.any() and \
            np.isnan(raw[dry]).all():
        data = _Arrays(wet_ca=np.where(dry[:, None], 0.0, raw))
    return _num(data, 'wet_ca', p, shape)


class _Arrays(dict):
    """Arrays by name, read as an ``.npz`` file's are (``files``, ``[name]``)."""

    @property
    def files(self) -> list[str]:
        return list(self)


def _get_text(data, key, p):
    if key not in data.files:
        raise BasisError(f'{p}: missing array {key!r} (not a {SCHEMA} file?)')
    arr = data[key]
    if arr.dtype.kind != 'U' or arr.ndim != 1:
        raise BasisError(f'{p}: array {key!r} must be 1-D text, got {arr.dtype} {arr.shape}')
    return arr


def check_family(f: Family, p: str = 'family') -> None:
    """
    Refuse a non-physical or inconsistent family, with one line.

    Checks: fractions (:func:`check_fractions`), finite arrays, frequencies, masses and
    density in the basis bounds, M_q, K_q, every A_q(s) and 6×6 symmetric positive
    semidefinite, zero added mass at s = 0, M_q = ΦᵀMΦ, the rigid block of A_q equal to the
    6×6, ``mass_kg`` equal to the rigid mass of M, the wet shapes (M_q + A_q)-normalised.
    """
    s = check_fractions(f.wetted_fraction, name=f'{p}: wetted_fraction')
    for name in _PER_FRACTION + _NUMERIC + _SCALARS:
        a = np.asarray(getattr(f, name), dtype=float)
        if not np.all(np.isfinite(a)):
            raise BasisError(f'{p}: array {name!r} has non-finite values')
    _in_range(p, 'wet_freq_hz', f.wet_freq_hz, *FREQ_RANGE_HZ, 'Hz')
    _in_range(p, 'dry_freq_hz', f.dry_freq_hz, *FREQ_RANGE_HZ, 'Hz')
    _in_range(p, 'mass_kg', f.mass_kg, *MASS_RANGE_KG, 'kg')
    _in_range(p, 'density_kg_m3', f.density_kg_m3, *DENSITY_RANGE, 'kg/m3')
    _in_range(p, 'displaced_mass_kg', f.displaced_mass_kg, 0.0, MASS_RANGE_KG[1], 'kg')
    _in_range(p, 'damping_ratio', f.damping_ratio, 0.0, 9.999, '')
    if not f.x_tail_m < f.x_nose_m:
        raise BasisError(f'{p}: x_tail_m must be below x_nose_m')
    if set(f.coordinate_kind[:6]) != {'rigid'} or 'rigid' in set(f.coordinate_kind[6:]):
        raise BasisError(f'{p}: coordinate_kind must start with the 6 rigid DOFs, then modes')
    _symmetric_psd(p, 'mass_matrix', f.mass_matrix)
    _symmetric_psd(p, 'mass_q', f.mass_q)
    _symmetric_psd(p, 'stiffness_q', f.stiffness_q)
    _symmetric_psd(p, 'inertia_kgm2', f.inertia_kgm2)
    Phi = f.coordinate_shapes
    mq = Phi.T @ f.mass_matrix @ Phi
    if not np.allclose(mq, f.mass_q, rtol=1e-6, atol=1e-8 * np.abs(mq).max()):
        raise BasisError(f'{p}: mass_q differs from the mass matrix in coordinate_shapes')
    T = rigid_shapes(f.nodes_x, 0.0)
    m_rb = float(T[:, 0] @ f.mass_matrix @ T[:, 0])
    if not abs(m_rb - f.mass_kg) <= 1e-6 * max(abs(m_rb), f.mass_kg):
        raise BasisError(f'{p}: mass_kg = {f.mass_kg:.6g} differs from the mass of '
                         f'mass_matrix ({m_rb:.6g} kg)')
    scale = max(float(np.abs(f.mass_q).max()), 1e-300)
    for i, si in enumerate(s):
        aq, ra = f.added_mass_q[i], f.rigid_added_mass[i]
        _symmetric_psd(p, f'added_mass_q at s = {si:g}', aq)
        _symmetric_psd(p, f'rigid_added_mass at s = {si:g}', ra)
        if si == 0 and (np.any(aq != 0) or np.any(ra != 0)):
            raise BasisError(f'{p}: the added mass at s = 0 (out of the water) must be zero')
        tol = 1e-6 * max(float(np.abs(ra).max()), 1e-9 * scale)
        if not np.allclose(aq[:6, :6], ra, rtol=1e-5, atol=tol):
            raise BasisError(f'{p}: the rigid block of added_mass_q differs from '
                             f'rigid_added_mass at s = {si:g}')
        y = f.wet_shapes_q[i]
        gm = np.einsum('ij,ij->j', y, (f.mass_q + aq) @ y)
        if y.shape[1] and not np.allclose(gm, 1.0, rtol=1e-6):
            raise BasisError(f'{p}: wet_shapes_q at s = {si:g} are not mass-normalised '
                             f'(max |yᵀ(M+A)y − 1| = {np.max(np.abs(gm - 1)):.2e})')


def family_from_result(result, *, body, damping_ratio: float = DEFAULT_DAMPING_RATIO) -> Family:
    """Assemble a :class:`Family` from a :class:`...core.modal.family.FamilyResult` of ``body``."""
    from .build import resolve_hydrodynamics
    x0 = result.x_origin
    r = result
    L = body.meridian.length
    cb = np.zeros((r.fractions.size, 3))
    cb[:, 0] = r.centre_of_buoyancy_x
    prov = {
        'schema': SCHEMA, 'package_version': __version__, 'body_name': body.name,
        'body_yaml': body.source_text, 'body_sha256': body.source_sha256,
        'panels': r.n_panels, 'elements': int(r.nodes_x.size - 1),
        'coordinate_modes_per_kind': int(max(sum(1 for m in r.dry if m.kind == kd)
                                             for kd in set(m.kind for m in r.dry))),
        'crossing': 'axial, tail wetted first; waterline at x_tail + s L',
    }
    full = body.with_immersion(wetted_fraction=1.0, free_surface='none')
    return Family(
        nodes_x=r.nodes_x, beam_model=r.model, props=r.props, mass_matrix=r.M,
        coordinate_shapes=r.coordinates, coordinate_names=np.array(r.coordinate_names),
        coordinate_kind=np.array(r.coordinate_kind),
        dry_freq_hz=np.array([m.freq_hz for m in r.dry]), stiffness_q=r.stiffness_q,
        mass_q=r.mass_q, wetted_fraction=r.fractions, added_mass_q=r.added_mass_q,
        rigid_added_mass=r.rigid_added_mass, wet_freq_hz=r.wet_freq_hz,
        wet_names=np.array(r.wet_names), wet_kind=np.array(r.wet_kind),
        wet_shapes_q=r.wet_shapes_q, wet_ca=r.wet_ca, wet_added_mass_kg=r.wet_added_mass,
        damping_ratio=np.full(len(r.wet_names), float(damping_ratio)),
        x_waterline_m=body.meridian.x_tail - x0 + r.fractions * L,
        wetted_volume_m3=r.wetted_volume, displaced_mass_kg=r.rho * r.wetted_volume,
        centre_of_buoyancy_m=cb, displaced_line_density=r.line_density,
        added_mass_convergence=r.convergence, mass_kg=r.mass, inertia_kgm2=r.inertia,
        centre_of_gravity_m=np.asarray(r.centre_of_gravity, dtype=float),
        density_kg_m3=r.rho, x_tail_m=body.meridian.x_tail - x0,
        x_nose_m=body.meridian.x_nose - x0, x_origin_in_body_file_m=x0,
        free_surface=r.free_surface, provenance=prov,
        hydrodynamics=(None if body.hydrodynamics is None else
                       resolve_hydrodynamics(full, r.nodes_x + x0, x0)))

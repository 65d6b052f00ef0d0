"""
Wet modal basis files: ``.npz`` without pickled objects (doc/design.md §5).

Schema ``hydroelastic_basis/1``, or ``/2`` for a body whose centre of gravity is off the
axis (an older reader, which would ignore the offset, then refuses the file). Both load. All
arrays are numeric or fixed-width unicode; the provenance is a JSON string.

Optional parts (absent in older files, which load with their defaults):

- ``centre_of_gravity_m`` (3,): r_g from the origin (on the hull axis at the x of the centre
  of mass), zeros when absent; ``inertia_kgm2`` is about the centre of gravity;
- the resolved hull hydrodynamics (:class:`~...core.loads.hydrodynamics.HullHydrodynamics`):
  ``hydro_strips`` (4, n) = strip x, length, diameter, C_dc, and ``hydro_json`` (scalars, fin
  table, provenance of every value); ``hydrodynamics`` is None when absent.

Loading refuses pickles (``allow_pickle=False``), checks every
key, dtype, shape and finiteness, and raises :class:`BasisError` with one line.

Physics checks (:func:`check_basis`, run on load and before every save): frequencies in
:data:`FREQ_RANGE_HZ`, masses, density and wetted fraction within physical bounds, the
structural and added-mass matrices symmetric with a non-negative diagonal (and positive
semidefinite, checked by eigenvalues up to :data:`_EIG_CHECK_MAX` DOFs), ``mass_kg`` equal to
the rigid-body mass of the mass matrix, and the wet modes (M + A)-normalised. Saving writes
a temporary file beside the target and renames it, so a failure never leaves a partial file
in place of an existing one.

Frames: stations and shapes are in the body frame ``base_link`` (origin at the structural
centre of mass, x toward the nose); ``x_origin_in_body_file_m`` maps back to the body file.
Mode shapes are full 6-DOF-per-node vectors (:mod:`...core.modal.dofs`), wet ones normalised
ψᵀ(M + A)ψ = 1, dry ones φᵀMφ = 1.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import secrets
import zipfile
import zlib

import numpy as np

from ..errors import BasisError
from ... import __version__
from ...core.loads.hydrodynamics import Fin, HullHydrodynamics
from ...core.modal.beam import BeamProperties
from ...core.modal.dofs import rigid_shapes

SCHEMA = 'hydroelastic_basis/1'
#: Schema of a file whose centre of gravity is off the axis.
SCHEMA_OFFSET_CG = 'hydroelastic_basis/2'
SCHEMAS = (SCHEMA, SCHEMA_OFFSET_CG)
#: Schema of a basis family over the wetted fraction (:mod:`.family`), refused here.
FAMILY_SCHEMA = 'hydroelastic_basis_family/1'
HYDRO_SCALARS = ('density_kg_m3', 'axial_cd', 'axial_area_m2', 'hull_lift_coefficient',
                 'hull_lift_area_m2', 'hull_lift_x_m', 'axis_z_m')
FIN_FIELDS = ('name', 'x_m', 'roll_deg', 'area_m2', 'lift_slope_per_rad', 'stall_deg', 'span_m',
              'cd0', 'efficiency')
PROP_FIELDS = ('EA', 'EIy', 'EIz', 'GAy', 'GAz', 'GJ', 'mass', 'rot_y', 'rot_z', 'polar')
DEFAULT_DAMPING_RATIO = 0.02
#: Natural frequencies a basis may hold (Hz): a period above 1000 s is no structure, and
#: above 10 MHz a beam model of a vehicle hull has long stopped being one.
FREQ_RANGE_HZ = (1e-3, 1e7)
#: Structural mass of a body (kg): 1 mg to 10 Mt.
MASS_RANGE_KG = (1e-6, 1e10)
#: Fluid density (kg/m3), as in the body file's bounds.
DENSITY_RANGE = (0.1, 2.5e4)
#: Largest matrix checked for positive semidefiniteness by its eigenvalues.
_EIG_CHECK_MAX = 3000


@dataclass(frozen=True)
class Basis:
    """A loaded, validated wet modal basis."""

    nodes_x: np.ndarray               # (n,) body frame
    beam_model: str
    props: BeamProperties
    mass_matrix: np.ndarray           # (6n, 6n) structural
    added_mass_matrix: np.ndarray     # (6n, 6n)
    wet_shapes: np.ndarray            # (6n, k)
    wet_freq_hz: np.ndarray           # (k,)
    wet_kind: np.ndarray              # (k,) str
    wet_names: np.ndarray             # (k,) str
    dry_shapes: np.ndarray            # (6n, kd)
    dry_freq_hz: np.ndarray
    dry_names: np.ndarray
    damping_ratio: np.ndarray         # (k,) default modal damping
    rigid_added_mass: np.ndarray      # (6, 6) about the origin
    mass_kg: float
    inertia_kgm2: np.ndarray          # (3, 3) about the centre of gravity
    displaced_mass_kg: float          # wetted volume × ρ
    centre_of_buoyancy_m: np.ndarray  # (3,) body frame
    displaced_line_density: np.ndarray  # (n-1,) kg/m, wetted ρπr² per element
    density_kg_m3: float
    x_tail_m: float
    x_nose_m: float
    x_origin_in_body_file_m: float
    wetted_fraction: float
    free_surface: str
    provenance: dict
    sha256: str = ''
    centre_of_gravity_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    hydrodynamics: HullHydrodynamics | None = None

    @property
    def n_modes(self) -> int:
        return int(self.wet_freq_hz.size)

    @property
    def length_m(self) -> float:
        return self.x_nose_m - self.x_tail_m

    @property
    def identity(self) -> str:
        """Short identity for diagnostics: body name, immersion and content hash."""
        name = self.provenance.get('body_name', 'body')
        return f'{name} f={self.wetted_fraction:g} {self.free_surface} #{self.sha256[:12]}'


def save_basis(path: str | Path, basis: Basis) -> None:
    """
    Write ``basis`` to ``path`` (compressed npz, no object arrays), atomically.

    Raises
    ------
    BasisError
        The basis fails :func:`check_basis`; nothing is written.

    """
    offset = bool(np.any(np.asarray(basis.centre_of_gravity_m) != 0.0))
    arrays = {
        'schema': np.array(SCHEMA_OFFSET_CG if offset else SCHEMA),
        'provenance': np.array(json.dumps(basis.provenance, sort_keys=True)),
        'nodes_x': basis.nodes_x,
        'beam_model': np.array(basis.beam_model),
        'beam_props': np.vstack([getattr(basis.props, f) for f in PROP_FIELDS]),
        'mass_matrix': basis.mass_matrix,
        'added_mass_matrix': basis.added_mass_matrix,
        'wet_shapes': basis.wet_shapes,
        'wet_freq_hz': basis.wet_freq_hz,
        'wet_kind': np.asarray(basis.wet_kind, dtype='U16'),
        'wet_names': np.asarray(basis.wet_names, dtype='U32'),
        'dry_shapes': basis.dry_shapes,
        'dry_freq_hz': basis.dry_freq_hz,
        'dry_names': np.asarray(basis.dry_names, dtype='U32'),
        'damping_ratio': basis.damping_ratio,
        'rigid_added_mass': basis.rigid_added_mass,
        'mass_kg': np.array(basis.mass_kg),
        'inertia_kgm2': basis.inertia_kgm2,
        'displaced_mass_kg': np.array(basis.displaced_mass_kg),
        'centre_of_buoyancy_m': basis.centre_of_buoyancy_m,
        'displaced_line_density': basis.displaced_line_density,
        'density_kg_m3': np.array(basis.density_kg_m3),
        'x_tail_m': np.array(basis.x_tail_m),
        'x_nose_m': np.array(basis.x_nose_m),
        'x_origin_in_body_file_m': np.array(basis.x_origin_in_body_file_m),
        'wetted_fraction': np.array(basis.wetted_fraction),
        'free_surface': np.array(basis.free_surface),
    }
    if offset:
        arrays['centre_of_gravity_m'] = np.asarray(basis.centre_of_gravity_m, dtype=float)
    if basis.hydrodynamics is not None:
        arrays.update(hydro_arrays(basis.hydrodynamics))
    p = Path(path)
    check_basis(basis, str(p))
    atomic_write(p, lambda fh: np.savez_compressed(fh, **arrays))


def atomic_write(path: str | Path, write) -> None:
    """
    Write ``path`` through ``write(fh)`` (binary) into a new file beside it, then rename it.

    An existing ``path`` is replaced only by a complete file. The file is created with mode
    0o666 less the process umask, as ``open`` would (0o644 under umask 022), not
    ``tempfile.mkstemp``'s 0o600; a missing parent directory is created.
    """
    p = Path(path)
    if p.parent and not p.parent.exists():
        p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.parent / f'.{p.name}.{secrets.token_hex(8)}.tmp'
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)   # the kernel applies umask
    try:
        with os.fdopen(fd, 'wb') as fh:
            write(fh)
        os.replace(tmp, p)
    except BaseException:
        os.unlink(tmp)
        raise


def hydro_arrays(h: HullHydrodynamics) -> dict[str, np.ndarray]:
    """Return the arrays that store ``h`` in a basis file (``hydro_strips``, ``hydro_json``)."""
    doc = {k: float(getattr(h, k)) for k in HYDRO_SCALARS}
    doc['fins'] = [{k: getattr(f, k) if k == 'name' else float(getattr(f, k))
                    for k in FIN_FIELDS} for f in h.fins]
    doc['provenance'] = dict(h.provenance)
    return {'hydro_strips': np.vstack([h.strip_x_m, h.strip_length_m, h.strip_diameter_m,
                                       h.strip_cdc]),
            'hydro_json': np.array(json.dumps(doc, sort_keys=True))}


def _hydrodynamics(data, p: str) -> HullHydrodynamics | None:
    have = [k in data.files for k in ('hydro_strips', 'hydro_json')]
    if not any(have):
        return None
    if not all(have):
        raise BasisError(f'{p}: hydro_strips and hydro_json must come together')
    strips = _num(data, 'hydro_strips', p)
    if strips.ndim != 2 or strips.shape[0] != 4:
        raise BasisError(f"{p}: array 'hydro_strips' has shape {strips.shape}, expected "
                         f'(4, n)')
    try:
        doc = json.loads(_str(data, 'hydro_json', p))
    except json.JSONDecodeError:
        raise BasisError(f'{p}: hydro_json is not valid JSON') from None
    if not isinstance(doc, dict) or not isinstance(doc.get('fins'), list) or \
            not isinstance(doc.get('provenance'), dict):
        raise BasisError(f'{p}: hydro_json must be an object with fins and provenance')
    try:
        fins = []
        for i, f in enumerate(doc['fins']):
            if not isinstance(f, dict) or set(f) != set(FIN_FIELDS) or \
                    not isinstance(f['name'], str):
                raise BasisError(f'{p}: hydro_json fin {i} must have exactly the fields '
                                 f'{", ".join(FIN_FIELDS)}')
            fins.append(Fin(**f))
        missing = [k for k in HYDRO_SCALARS if not isinstance(doc.get(k), (int, float))
                   or isinstance(doc.get(k), bool)]
        if missing:
            raise BasisError(f'{p}: hydro_json lacks the number {missing[0]!r}')
        return HullHydrodynamics(
            **{k: float(doc[k]) for k in HYDRO_SCALARS}, strip_x_m=strips[0],
            strip_length_m=strips[1], strip_diameter_m=strips[2], strip_cdc=strips[3],
            fins=tuple(fins), provenance=doc['provenance'])
    except (ValueError, TypeError) as exc:
        raise BasisError(f'{p}: hydrodynamics: {exc}') from None


def _get(data, key: str, path: str):
    if key not in data.files:
        raise BasisError(f'{path}: missing array {key!r} (not a {SCHEMA} file?)')
    arr = data[key]
    if arr.dtype.kind == 'O':
        raise BasisError(f'{path}: array {key!r} holds objects; refusing')
    return arr


def _num(data, key, path, shape=None, *, positive=False):
    arr = _get(data, key, path)
    if arr.dtype.kind not in 'fiu':
        raise BasisError(f'{path}: array {key!r} must be numeric, got dtype {arr.dtype}')
    arr = np.asarray(arr, dtype=float)
    if shape is not None and arr.shape != shape:
        raise BasisError(f'{path}: array {key!r} has shape {arr.shape}, expected {shape}')
    if not np.all(np.isfinite(arr)):
        raise BasisError(f'{path}: array {key!r} has non-finite values')
    if positive and not np.all(arr > 0):
        raise BasisError(f'{path}: array {key!r} must be > 0')
    return arr


def _str(data, key, path, shape=()):
    arr = _get(data, key, path)
    if arr.dtype.kind != 'U' or arr.shape != shape:
        raise BasisError(f'{path}: array {key!r} must be text of shape {shape}, '
                         f'got {arr.dtype} {arr.shape}')
    return arr if shape else str(arr)


def load_basis(path: str | Path) -> Basis:
    """Load and validate a basis file; any problem is a one-line :class:`BasisError`."""
    return load_npz(path, 'basis file', _validate)


def load_npz(path: str | Path, what: str, validate):
    """
    Read an .npz file safely and return ``validate(data, path, sha256)``.

    No pickles; every read, archive or validation problem is a one-line :class:`BasisError`
    that names the file and ``what`` it should be (shared by the basis and the family files).
    """
    import hashlib
    import io as _io
    import tokenize
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise BasisError(f'{p}: no such {what}') from None
    except OSError as exc:
        raise BasisError(f'{p}: cannot read {what}: {exc.strerror or exc}') from None
    try:
        data = np.load(_io.BytesIO(raw), allow_pickle=False)
    except (ValueError, OSError, zipfile.BadZipFile, EOFError, zlib.error, SyntaxError,
            tokenize.TokenError) as exc:
        raise BasisError(f'{p}: not a readable .npz {what} ({type(exc).__name__})') from None
    if not hasattr(data, 'files'):
        raise BasisError(f'{p}: not an .npz archive')
    try:
        return validate(data, str(p), hashlib.sha256(raw).hexdigest())
    except BasisError:
        raise
    except (ValueError, KeyError, TypeError, zipfile.BadZipFile, EOFError, OSError,
            MemoryError, zlib.error, np.linalg.LinAlgError, SyntaxError,
            tokenize.TokenError) as exc:
        # (a damaged .npy header reaches numpy's literal parser: SyntaxError, TokenError)
        raise BasisError(f'{p}: corrupt {what} ({type(exc).__name__}: {exc})'[:300]) from None


def beam_arrays(data, p: str) -> tuple:
    """Provenance, beam nodes, model and section properties of a basis or family file."""
    try:
        prov = json.loads(_str(data, 'provenance', p))
    except json.JSONDecodeError:
        raise BasisError(f'{p}: provenance is not valid JSON') from None
    if not isinstance(prov, dict):
        raise BasisError(f'{p}: provenance must be a JSON object')
    nodes = _num(data, 'nodes_x', p)
    if nodes.ndim != 1 or nodes.size < 2 or np.any(np.diff(nodes) <= 0):
        raise BasisError(f'{p}: nodes_x must be a strictly increasing 1-D array')
    model = _str(data, 'beam_model', p)
    if model not in ('euler', 'timoshenko'):
        raise BasisError(f'{p}: beam_model {model!r}, expected euler|timoshenko')
    pa = _num(data, 'beam_props', p, (len(PROP_FIELDS), nodes.size - 1))
    props = BeamProperties(**{f: pa[i].copy() for i, f in enumerate(PROP_FIELDS)})
    return prov, nodes, model, props


def _validate(data, p: str, sha: str) -> Basis:
    schema = _str(data, 'schema', p)
    if schema == FAMILY_SCHEMA:
        raise BasisError(f'{p}: a basis family over the wetted fraction ({schema}), not a '
                         f'single basis; load it with load_family')
    if schema not in SCHEMAS:
        raise BasisError(f'{p}: schema {schema!r}, expected {" or ".join(map(repr, SCHEMAS))}')
    if (schema == SCHEMA_OFFSET_CG) != ('centre_of_gravity_m' in data.files):
        raise BasisError(f'{p}: schema {schema!r} and centre_of_gravity_m go together')
    r_g = (_num(data, 'centre_of_gravity_m', p, (3,)) if 'centre_of_gravity_m' in data.files
           else np.zeros(3))
    prov, nodes, model, props = beam_arrays(data, p)
    n, ne = nodes.size, nodes.size - 1
    nd = 6 * n
    wet_f = _num(data, 'wet_freq_hz', p, positive=True)
    if wet_f.ndim != 1:
        raise BasisError(f'{p}: wet_freq_hz must be 1-D')
    k = wet_f.size
    dry_f = _num(data, 'dry_freq_hz', p, positive=True)
    kd = dry_f.size
    damping = _num(data, 'damping_ratio', p, (k,))
    if np.any(damping < 0) or np.any(damping >= 10):
        raise BasisError(f'{p}: damping_ratio must lie in [0, 10)')
    fs = _str(data, 'free_surface', p)
    if fs not in ('none', 'phi_zero'):
        raise BasisError(f'{p}: free_surface {fs!r}, expected none|phi_zero')
    mass = float(_num(data, 'mass_kg', p, (), positive=True))
    inertia = _num(data, 'inertia_kgm2', p, (3, 3))
    ra = _num(data, 'rigid_added_mass', p, (6, 6))
    if not np.allclose(ra, ra.T, rtol=1e-8, atol=1e-9 * max(np.abs(ra).max(), 1.0)):
        raise BasisError(f'{p}: rigid_added_mass is not symmetric')
    basis = Basis(
        nodes_x=nodes, beam_model=model, props=props,
        mass_matrix=_num(data, 'mass_matrix', p, (nd, nd)),
        added_mass_matrix=_num(data, 'added_mass_matrix', p, (nd, nd)),
        wet_shapes=_num(data, 'wet_shapes', p, (nd, k)), wet_freq_hz=wet_f,
        wet_kind=_str(data, 'wet_kind', p, (k,)), wet_names=_str(data, 'wet_names', p, (k,)),
        dry_shapes=_num(data, 'dry_shapes', p, (nd, kd)), dry_freq_hz=dry_f,
        dry_names=_str(data, 'dry_names', p, (kd,)), damping_ratio=damping,
        rigid_added_mass=ra, mass_kg=mass, inertia_kgm2=inertia,
        displaced_mass_kg=float(_num(data, 'displaced_mass_kg', p, ())),
        centre_of_buoyancy_m=_num(data, 'centre_of_buoyancy_m', p, (3,)),
        displaced_line_density=_num(data, 'displaced_line_density', p, (ne,)),
        density_kg_m3=float(_num(data, 'density_kg_m3', p, (), positive=True)),
        x_tail_m=float(_num(data, 'x_tail_m', p, ())),
        x_nose_m=float(_num(data, 'x_nose_m', p, ())),
        x_origin_in_body_file_m=float(_num(data, 'x_origin_in_body_file_m', p, ())),
        wetted_fraction=float(_num(data, 'wetted_fraction', p, (), positive=True)),
        free_surface=fs, provenance=prov, sha256=sha, centre_of_gravity_m=r_g,
        hydrodynamics=_hydrodynamics(data, p))
    check_basis(basis, p)
    return basis


def _in_range(p: str, name: str, values, low: float, high: float, unit: str) -> None:
    v = np.atleast_1d(np.asarray(values, dtype=float))
    bad = ~((v >= low) & (v <= high))
    if np.any(bad):
        raise BasisError(f'{p}: {name} must lie in {low:g}..{high:g} {unit}, got '
                         f'{v[bad][0]:.6g}')


def _symmetric_psd(p: str, name: str, a: np.ndarray) -> None:
    scale = float(np.abs(a).max()) if a.size else 0.0
    if not np.allclose(a, a.T, rtol=1e-8, atol=1e-9 * max(scale, 1e-300)):
        raise BasisError(f'{p}: {name} is not symmetric')
    if np.any(np.diag(a) < -1e-12 * scale):
        raise BasisError(f'{p}: {name} has a negative diagonal entry')
    if 0 < a.shape[0] <= _EIG_CHECK_MAX:
        low = float(np.linalg.eigvalsh(a).min())
        if low < -1e-9 * scale:
            raise BasisError(f'{p}: {name} is not positive semidefinite (eigenvalue {low:.3g})')


def check_basis(basis: Basis, p: str = 'basis') -> None:
    """
    Refuse a non-physical or inconsistent basis (see the module docstring).

    Parameters
    ----------
    basis : Basis
        The basis to check.
    p : str
        Name of the file, for the message.

    Raises
    ------
    BasisError
        One line naming the array, the value and the expected range.

    """
    arrays = {f: getattr(basis, f) for f in (
        'nodes_x', 'mass_matrix', 'added_mass_matrix', 'wet_shapes', 'wet_freq_hz',
        'dry_shapes', 'dry_freq_hz', 'damping_ratio', 'rigid_added_mass', 'inertia_kgm2',
        'centre_of_buoyancy_m', 'displaced_line_density', 'centre_of_gravity_m')}
    arrays.update({f: getattr(basis.props, f) for f in PROP_FIELDS})
    for name, a in arrays.items():
        if not np.all(np.isfinite(np.asarray(a, dtype=float))):
            raise BasisError(f'{p}: array {name!r} has non-finite values')
    scalars = ('mass_kg', 'displaced_mass_kg', 'density_kg_m3', 'x_tail_m', 'x_nose_m',
               'x_origin_in_body_file_m', 'wetted_fraction')
    for name in scalars:
        if not np.isfinite(getattr(basis, name)):
            raise BasisError(f'{p}: {name} is not finite')
    nd, k = 6 * basis.nodes_x.size, basis.wet_freq_hz.size
    if basis.mass_matrix.shape != (nd, nd) or basis.added_mass_matrix.shape != (nd, nd):
        raise BasisError(f'{p}: mass matrices must be {nd}x{nd} for {basis.nodes_x.size} nodes')
    if basis.wet_shapes.shape != (nd, k):
        raise BasisError(f'{p}: wet_shapes has shape {basis.wet_shapes.shape}, expected '
                         f'{(nd, k)}')
    _in_range(p, 'wet_freq_hz', basis.wet_freq_hz, *FREQ_RANGE_HZ, 'Hz')
    _in_range(p, 'dry_freq_hz', basis.dry_freq_hz, *FREQ_RANGE_HZ, 'Hz')
    _in_range(p, 'mass_kg', basis.mass_kg, *MASS_RANGE_KG, 'kg')
    _in_range(p, 'density_kg_m3', basis.density_kg_m3, *DENSITY_RANGE, 'kg/m3')
    _in_range(p, 'wetted_fraction', basis.wetted_fraction, 0.01, 1.0, '')
    _in_range(p, 'displaced_mass_kg', basis.displaced_mass_kg, 0.0, MASS_RANGE_KG[1], 'kg')
    _in_range(p, 'displaced_line_density', basis.displaced_line_density, 0.0,
              MASS_RANGE_KG[1], 'kg/m')
    _in_range(p, 'nodes_x', basis.nodes_x, -2e4, 2e4, 'm')
    if not basis.x_tail_m < basis.x_nose_m:
        raise BasisError(f'{p}: x_tail_m must be below x_nose_m')
    _symmetric_psd(p, 'mass_matrix', basis.mass_matrix)
    _symmetric_psd(p, 'added_mass_matrix', basis.added_mass_matrix)
    _symmetric_psd(p, 'inertia_kgm2', basis.inertia_kgm2)
    _symmetric_psd(p, 'rigid_added_mass', basis.rigid_added_mass)
    T = rigid_shapes(basis.nodes_x, 0.0)
    m_rb = float(T[:, 0] @ basis.mass_matrix @ T[:, 0])
    if not abs(m_rb - basis.mass_kg) <= 1e-6 * max(abs(m_rb), basis.mass_kg):
        raise BasisError(f'{p}: mass_kg = {basis.mass_kg:.6g} differs from the mass of '
                         f'mass_matrix ({m_rb:.6g} kg)')
    r_g = np.asarray(basis.centre_of_gravity_m, dtype=float)
    if r_g.shape != (3,):
        raise BasisError(f'{p}: centre_of_gravity_m must have shape (3,), got {r_g.shape}')
    # the first moment of mass_matrix about the origin is m r_g (Fossen's -m S(r_g) block)
    mrr = T.T @ basis.mass_matrix @ T
    first = np.array([mrr[1, 5] - mrr[2, 4], mrr[2, 3] - mrr[0, 5],
                      mrr[0, 4] - mrr[1, 3]]) / (2 * m_rb)
    tol = 1e-6 * max(basis.x_nose_m - basis.x_tail_m, 1e-300)
    if not np.all(np.abs(first - r_g) <= tol):
        raise BasisError(f'{p}: centre_of_gravity_m {np.round(r_g, 6).tolist()} differs from '
                         f'the first moment of mass_matrix ({np.round(first, 6).tolist()} m)')
    if basis.hydrodynamics is not None:
        _check_hydrodynamics(basis, p)
    # the wet modes must be mass-normalised: a cheap consistency check of the whole file
    B = basis.mass_matrix + basis.added_mass_matrix
    gm = np.einsum('ij,ij->j', basis.wet_shapes, B @ basis.wet_shapes)
    if k and not np.allclose(gm, 1.0, rtol=1e-6):
        raise BasisError(f'{p}: wet_shapes are not mass-normalised (max |ψᵀ(M+A)ψ − 1| = '
                         f'{np.max(np.abs(gm - 1)):.2e})')


def _check_hydrodynamics(basis: Basis, p: str) -> None:
    """Refuse hydrodynamics off the hull, or of another fluid than the basis."""
    h = basis.hydrodynamics
    lo, hi = basis.x_tail_m, basis.x_nose_m
    tol = 1e-9 * (hi - lo)
    if not abs(h.density_kg_m3 - basis.density_kg_m3) <= 1e-12 * basis.density_kg_m3:
        raise BasisError(f'{p}: hydrodynamics density {h.density_kg_m3:g} differs from the '
                         f'basis density {basis.density_kg_m3:g} kg/m3')
    if h.strip_x_m.size == 0:
        raise BasisError(f'{p}: hydrodynamics has no strips')
    ends = np.concatenate([h.strip_x_m - 0.5 * h.strip_length_m,
                           h.strip_x_m + 0.5 * h.strip_length_m])
    if ends.min() < lo - tol or ends.max() > hi + tol:
        raise BasisError(f'{p}: hydrodynamics strips reach outside the hull [{lo:g}, {hi:g}] m')
    _in_range(p, 'hydrodynamics strip_diameter_m', h.strip_diameter_m, 0.0,
              2.0 * (hi - lo), 'm')
    for name, x in [('hull_lift_x_m', h.hull_lift_x_m)] + [(f'fin {f.name} x_m', f.x_m)
                                                           for f in h.fins]:
        if not lo - tol <= x <= hi + tol:
            raise BasisError(f'{p}: hydrodynamics {name} = {x:g} m is outside the hull '
                             f'[{lo:g}, {hi:g}] m')


def basis_from_result(result, *, body, damping_ratio: float = DEFAULT_DAMPING_RATIO) -> Basis:
    """Assemble a :class:`Basis` from a :class:`~...core.modal.wet_modes.ModalResult` of ``body``."""  # noqa: E501
    from .build import fluid_problem, resolve_hydrodynamics
    prob = fluid_problem(body)
    x0 = result.x_origin
    wet, dry = result.wet, result.dry
    r_g = np.asarray(result.centre_of_gravity, dtype=float).copy()
    prov = {
        'schema': SCHEMA_OFFSET_CG if np.any(r_g != 0.0) else SCHEMA,
        'package_version': __version__,
        'body_name': body.name,
        'body_yaml': body.source_text,
        'body_sha256': body.source_sha256,
        'panels': result.added.n_panels,
        'elements': int(result.nodes_x.size - 1),
        'added_mass_convergence': result.added_mass_convergence,
    }
    return Basis(
        nodes_x=result.nodes_x, beam_model=result.model, props=result.props,
        mass_matrix=result.M, added_mass_matrix=result.added.beam,
        wet_shapes=np.column_stack([m.shape for m in wet]),
        wet_freq_hz=np.array([m.freq_hz for m in wet]),
        wet_kind=np.array([m.kind for m in wet]), wet_names=np.array([m.name for m in wet]),
        dry_shapes=np.column_stack([m.shape for m in dry]),
        dry_freq_hz=np.array([m.freq_hz for m in dry]),
        dry_names=np.array([m.name for m in dry]),
        damping_ratio=np.full(len(wet), float(damping_ratio)),
        rigid_added_mass=result.added.rigid, mass_kg=result.mass, inertia_kgm2=result.inertia,
        displaced_mass_kg=prob.rho * prob.wetted_volume,
        centre_of_buoyancy_m=np.array([prob.wetted_centroid_x - x0, 0.0, 0.0]),
        displaced_line_density=result.displaced_line_density,
        density_kg_m3=prob.rho, x_tail_m=body.meridian.x_tail - x0,
        x_nose_m=body.meridian.x_nose - x0, x_origin_in_body_file_m=x0,
        wetted_fraction=body.wetted_fraction, free_surface=body.free_surface, provenance=prov,
        centre_of_gravity_m=r_g,
        hydrodynamics=(None if body.hydrodynamics is None else
                       resolve_hydrodynamics(body, result.nodes_x + x0, x0)))

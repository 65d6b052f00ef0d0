"""
Property tests of the body parser, the other YAML readers and the basis loader.

On arbitrary and mutated input each either loads or raises the package's own typed error
(a HydroelasticError), never anything else.
"""
from __future__ import annotations

import io
from pathlib import Path
import zipfile

from hydroelastic_ros.io.errors import HydroelasticError
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.body import parse_body
from hydroelastic_ros.io.files.maneuver import parse_maneuver
from hydroelastic_ros.io.files.params import parameters_from_yaml
from hydroelastic_ros.io.files.yaml_load import safe_load
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
import yaml

DATA = Path(__file__).resolve().parent.parent.parent / 'data'
BODY_TEXT = (DATA / 'golden_body.yaml').read_text()
BODY_DOC = yaml.safe_load(BODY_TEXT)
GOLDEN = DATA / 'golden_basis.npz'
with np.load(GOLDEN, allow_pickle=False) as _d:
    BASIS = {k: _d[k] for k in _d.files}

FAST = settings(database=None, deadline=None, max_examples=150,
                suppress_health_check=[HealthCheck.too_slow])

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 6, 10 ** 6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.sampled_from([0, -1, 1e-300, 1e300, 1e308, 'euler', 'phi_zero', []]))
values = st.recursive(scalars, lambda kids: st.one_of(
    st.lists(kids, max_size=5), st.dictionaries(st.text(max_size=8), kids, max_size=5)),
    max_leaves=25)


def _paths(doc, prefix=()):
    """Every key path of a nested dict/list document."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


PATHS = [p for p in _paths(BODY_DOC) if p]


def _set(doc, path, value):
    import copy
    out = copy.deepcopy(doc)
    node = out
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return out


def _parses_or_typed_error(text: str) -> None:
    try:
        parse_body(text, source='prop')
    except HydroelasticError as exc:
        assert '\n' not in str(exc)


@FAST
@given(st.sampled_from(PATHS), values)
def test_body_with_one_value_replaced(path, value):
    _parses_or_typed_error(yaml.safe_dump(_set(BODY_DOC, path, value)))


@FAST
@given(values)
def test_arbitrary_document(doc):
    _parses_or_typed_error(yaml.safe_dump(doc))


@FAST
@given(st.data())
def test_body_text_mutated(data):
    text = BODY_TEXT
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(text)))
        op = data.draw(st.sampled_from(['insert', 'delete', 'replace']))
        ch = data.draw(st.sampled_from(list('[]{}:,-&*!|>\'"# \n\t0e.') + ['\x00', 'é']))
        if op == 'insert':
            text = text[:i] + ch + text[i:]
        elif op == 'delete':
            text = text[:i] + text[i + 1:]
        else:
            text = text[:i] + ch + text[i + 1:]
    _parses_or_typed_error(text)


@FAST
@given(values)
def test_other_readers_of_user_yaml(doc):
    text = yaml.safe_dump(doc)
    for fn in (lambda: parse_maneuver(text, 'prop'),
               lambda: parameters_from_yaml(text, source='prop')):
        try:
            fn()
        except HydroelasticError:
            pass


def test_safe_load_bounds_are_errors_of_yaml():
    for text in ('a: ' + '[' * 100 + ']' * 100, 'a: 1\na: 2\n', '{a: 1, a: 1}'):
        with pytest.raises(yaml.YAMLError):
            safe_load(text)
    assert safe_load('a: {b: [1, 2e3]}\n<<: {c: 1}\n') == {'a': {'b': [1, 2000.0]}, 'c': 1}


# ------------------------------------------------------------------------------ basis

arrays = st.one_of(
    st.sampled_from(['nan', 'inf', 'neg', 'tiny', 'huge', 'zero', 'scale', 'transpose',
                     'drop_row', 'scalar', 'text', 'int', 'empty', 'asym'])
)


def _mutate(a: np.ndarray, how: str) -> np.ndarray:
    f = np.array(a, dtype=float) if a.dtype.kind in 'fiu' else np.zeros(a.shape)
    if how == 'nan':
        return np.where(np.arange(f.size).reshape(f.shape) == 0, np.nan, f) if f.size else f
    if how == 'inf':
        return f + np.inf
    if how == 'neg':
        return -f - 1.0
    if how == 'tiny':
        return np.full_like(f, 1e-300)
    if how == 'huge':
        return np.full_like(f, 1e300)
    if how == 'zero':
        return np.zeros_like(f)
    if how == 'scale':
        return 3.0 * f
    if how == 'transpose':
        return f.T.copy()
    if how == 'drop_row':
        return f[:-1] if f.ndim and f.shape[0] else f
    if how == 'scalar':
        return np.array(1.0)
    if how == 'text':
        return np.array('junk')
    if how == 'int':
        return f.astype(np.int64) if np.all(np.isfinite(f)) else f
    if how == 'empty':
        return np.zeros((0,))
    if f.ndim == 2 and f.shape[0] == f.shape[1] and f.size > 1:
        g = f.copy()
        g[0, -1] += 1.0 + abs(g).max()
        return g
    return f


def _load_or_typed_error(raw: bytes, tmp: Path) -> None:
    p = tmp / 'mutated.npz'
    p.write_bytes(raw)
    try:
        load_basis(p)
    except HydroelasticError as exc:
        assert '\n' not in str(exc)


def _npz(d: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **d)
    return buf.getvalue()


@settings(database=None, deadline=None, max_examples=120,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(sorted(BASIS)), arrays), min_size=1, max_size=3))
def test_basis_arrays_mutated(tmp_path, edits):
    d = dict(BASIS)
    for key, how in edits:
        d[key] = _mutate(d[key], how)
    _load_or_typed_error(_npz(d), tmp_path)


@settings(database=None, deadline=None, max_examples=60,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.sampled_from(sorted(BASIS)))
def test_basis_array_missing(tmp_path, key):
    d = dict(BASIS)
    del d[key]
    _load_or_typed_error(_npz(d), tmp_path)


RAW = GOLDEN.read_bytes()


@settings(database=None, deadline=None, max_examples=80,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, len(RAW) - 1), st.integers(0, 7)), min_size=1,
                max_size=4))
def test_basis_bytes_flipped(tmp_path, flips):
    raw = bytearray(RAW)
    for pos, bit in flips:
        raw[pos] ^= 1 << bit
    _load_or_typed_error(bytes(raw), tmp_path)


def test_wet_frequency_1e300_and_1e_minus_300_refused(tmp_path):
    from hydroelastic_ros.io.errors import BasisError
    for v in (1e-300, 1e300):
        d = dict(BASIS)
        d['wet_freq_hz'] = np.full_like(d['wet_freq_hz'], v)
        p = tmp_path / 'f.npz'
        p.write_bytes(_npz(d))
        with pytest.raises(BasisError, match='wet_freq_hz must lie in'):
            load_basis(p)


def test_npz_is_a_zip():
    assert zipfile.is_zipfile(io.BytesIO(RAW))

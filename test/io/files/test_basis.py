"""Basis files: round trip, provenance, and refusal of pickles, bad shapes and NaN."""
from __future__ import annotations

from pathlib import Path

from hydroelastic_ros.io.errors import BasisError
from hydroelastic_ros.io.files.basis import load_basis, save_basis, SCHEMA, SCHEMA_OFFSET_CG
from hydroelastic_ros.io.files.paths import CASE_A, CASE_B, shipped
import numpy as np
import pytest

DATA = Path(__file__).resolve().parent.parent.parent / 'data'
GOLDEN = DATA / 'golden_basis.npz'


def _arrays(path):
    with np.load(path, allow_pickle=False) as d:
        return {k: d[k] for k in d.files}


def _write(path, arrays):
    with open(path, 'wb') as fh:
        np.savez(fh, **arrays)


def test_round_trip_and_provenance(tmp_path):
    b = load_basis(GOLDEN)
    assert b.provenance['schema'] == SCHEMA_OFFSET_CG      # its ballast is below the axis
    assert 'golden_body' in b.provenance['body_yaml']
    assert len(b.provenance['body_sha256']) == 64 and b.provenance['package_version']
    out = tmp_path / 'copy.npz'
    save_basis(out, b)
    c = load_basis(out)
    np.testing.assert_array_equal(c.wet_shapes, b.wet_shapes)
    np.testing.assert_array_equal(c.rigid_added_mass, b.rigid_added_mass)
    assert list(c.wet_names) == list(b.wet_names)
    assert c.damping_ratio.shape == (b.n_modes,) and np.all(c.damping_ratio == 0.02)


@pytest.mark.parametrize('name', [CASE_A, CASE_B])
def test_shipped_bases_load(name):
    b = load_basis(shipped(name))
    assert b.n_modes > 6 and b.mass_kg > 0
    assert 'paper_body' in b.identity


def test_refuses_pickled_objects(tmp_path):
    a = _arrays(GOLDEN)
    a['wet_names'] = np.array([object()] * a['wet_names'].size, dtype=object)
    p = tmp_path / 'pickled.npz'
    _write(p, a)
    with pytest.raises(BasisError):
        load_basis(p)


@pytest.mark.parametrize('key,value,needle', [
    ('wet_shapes', lambda v: v[:, :-1], 'shape'),
    ('mass_matrix', lambda v: np.where(np.eye(v.shape[0]) > 0, np.nan, v), 'non-finite'),
    ('schema', lambda v: np.array('something_else/1'), 'schema'),
    ('rigid_added_mass', lambda v: v + np.triu(np.ones((6, 6)), 1), 'symmetric'),
    ('wet_freq_hz', lambda v: -v, '> 0'),
    ('wet_shapes', lambda v: 2 * v, 'mass-normalised'),
])
def test_rejects_inconsistent_content(tmp_path, key, value, needle):
    a = _arrays(GOLDEN)
    a[key] = value(a[key])
    p = tmp_path / 'bad.npz'
    _write(p, a)
    with pytest.raises(BasisError) as err:
        load_basis(p)
    assert needle in str(err.value) and '\n' not in str(err.value)


def test_missing_key_truncated_and_garbage(tmp_path):
    a = _arrays(GOLDEN)
    del a['centre_of_buoyancy_m']
    p = tmp_path / 'missing.npz'
    _write(p, a)
    with pytest.raises(BasisError, match='centre_of_buoyancy_m'):
        load_basis(p)
    raw = GOLDEN.read_bytes()
    (tmp_path / 'cut.npz').write_bytes(raw[: len(raw) // 2])
    with pytest.raises(BasisError):
        load_basis(tmp_path / 'cut.npz')
    (tmp_path / 'junk.npz').write_bytes(b'\x00' * 100)
    with pytest.raises(BasisError):
        load_basis(tmp_path / 'junk.npz')
    with pytest.raises(BasisError, match='no such'):
        load_basis(tmp_path / 'nope.npz')


@pytest.mark.parametrize('key,value,needle', [
    ('wet_freq_hz', lambda v: np.full_like(v, 1e-300), 'wet_freq_hz must lie in'),
    ('dry_freq_hz', lambda v: v * 1e9, 'dry_freq_hz must lie in'),
    ('mass_kg', lambda v: v * 1e300, 'mass_kg must lie in'),
    ('mass_kg', lambda v: v * 1.01, 'differs from the mass of mass_matrix'),
    ('density_kg_m3', lambda v: np.array(1e308), 'density_kg_m3 must lie in'),
    ('mass_matrix', lambda v: v - 2 * np.diag(np.diag(v)), 'negative diagonal'),
    ('added_mass_matrix', lambda v: v + np.triu(np.ones(v.shape), 1), 'not symmetric'),
    ('inertia_kgm2', lambda v: -v, 'inertia_kgm2'),
    ('wetted_fraction', lambda v: np.array(1e-300), 'wetted_fraction must lie in'),
])
def test_rejects_non_physical_content(tmp_path, key, value, needle):
    a = _arrays(GOLDEN)
    a[key] = value(a[key])
    p = tmp_path / 'bad.npz'
    _write(p, a)
    with pytest.raises(BasisError, match=needle) as err:
        load_basis(p)
    assert '\n' not in str(err.value)


def test_save_refuses_non_physical_and_keeps_existing_file(tmp_path):
    import dataclasses
    b = load_basis(GOLDEN)
    out = tmp_path / 'b.npz'
    out.write_bytes(b'precious')
    bad = dataclasses.replace(b, wet_freq_hz=np.full_like(b.wet_freq_hz, 1e-300))
    with pytest.raises(BasisError, match='wet_freq_hz'):
        save_basis(out, bad)
    assert out.read_bytes() == b'precious'
    assert [p.name for p in tmp_path.iterdir()] == ['b.npz']      # no temporary left
    save_basis(out, b)
    assert load_basis(out).n_modes == b.n_modes


# ------------------------------------------------------------------ hydrodynamics and r_g

DEMO = shipped('demo_vehicle.npz')


def test_old_basis_loads_without_hydrodynamics_and_with_zero_cg(tmp_path):
    # a file of the first schema: no hydrodynamics arrays, no centre of gravity (the paper
    # body: its centre of mass is on the axis)
    with np.load(shipped(CASE_B), allow_pickle=False) as d:
        arrays = {k: d[k] for k in d.files
                  if k not in ('hydro_strips', 'hydro_json', 'centre_of_gravity_m')}
    arrays['schema'] = np.array(SCHEMA)
    old = tmp_path / 'old.npz'
    np.savez(old, **arrays)
    b = load_basis(old)
    assert b.hydrodynamics is None
    np.testing.assert_array_equal(b.centre_of_gravity_m, np.zeros(3))


def test_hydrodynamics_and_cg_round_trip(tmp_path):
    b = load_basis(DEMO)
    assert b.provenance['schema'] == 'hydroelastic_basis/2'
    assert b.centre_of_gravity_m[2] < 0 and b.hydrodynamics is not None
    out = tmp_path / 'copy.npz'
    save_basis(out, b)
    c = load_basis(out)
    h, g = b.hydrodynamics, c.hydrodynamics
    np.testing.assert_array_equal(c.centre_of_gravity_m, b.centre_of_gravity_m)
    for k in ('strip_x_m', 'strip_length_m', 'strip_diameter_m', 'strip_cdc'):
        np.testing.assert_array_equal(getattr(g, k), getattr(h, k))
    assert g.fins == h.fins and g.provenance == h.provenance and len(g.fins) == 4
    assert all(getattr(g, k) == getattr(h, k) for k in ('axial_cd', 'axial_area_m2',
                                                        'hull_lift_coefficient',
                                                        'hull_lift_x_m', 'density_kg_m3'))
    # the strips sit on the beam element midpoints and tile the hull
    mid = 0.5 * (b.nodes_x[1:] + b.nodes_x[:-1])
    np.testing.assert_allclose(h.strip_x_m, mid, rtol=0, atol=1e-12)
    assert h.strip_length_m.sum() == pytest.approx(b.length_m, rel=1e-12)
    assert all(v == 'given' or v.startswith('default: ') for v in h.provenance.values())


def test_paper_bases_carry_the_default_section():
    a, b = load_basis(shipped(CASE_A)), load_basis(shipped(CASE_B))
    assert a.hydrodynamics.provenance['axial_cd'].startswith('default: ')
    assert not a.hydrodynamics.fins
    np.testing.assert_array_equal(a.centre_of_gravity_m, np.zeros(3))
    # Case B: the strips above the waterline carry no diameter
    wet = b.hydrodynamics.strip_diameter_m > 0
    x_wl = b.x_tail_m + 0.5 * b.length_m
    assert np.all(b.hydrodynamics.strip_x_m[~wet] > x_wl - 0.1)
    assert wet.sum() < wet.size


@pytest.mark.parametrize('damage,word', [
    ({'centre_of_gravity_m': np.array([0.0, 0.0, -0.5])}, 'first moment'),
    ({'schema': np.array(SCHEMA)}, 'go together'),
    ({'hydro_json': None}, 'together'),
    ({'hydro_strips': np.zeros((3, 4))}, 'hydro_strips'),
    ({'hydro_json': np.array('{"fins": []}')}, 'hydro_json'),
    ({'hydro_json': np.array('not json')}, 'JSON'),
])
def test_damaged_hydrodynamics_or_cg_is_refused(tmp_path, damage, word):
    arrays = _arrays(DEMO)
    for k, v in damage.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    _write(tmp_path / 'bad.npz', arrays)
    with pytest.raises(BasisError, match=word):
        load_basis(tmp_path / 'bad.npz')


def test_fin_outside_the_hull_is_refused(tmp_path):
    import json
    arrays = _arrays(DEMO)
    doc = json.loads(str(arrays['hydro_json']))
    doc['fins'][0]['x_m'] = 99.0
    arrays['hydro_json'] = np.array(json.dumps(doc))
    _write(tmp_path / 'bad.npz', arrays)
    with pytest.raises(BasisError, match='outside the hull'):
        load_basis(tmp_path / 'bad.npz')


def test_damaged_npy_header_is_one_line(tmp_path):
    """A .npy header that no longer parses (numpy's literal parser) is a BasisError."""
    import io
    import zipfile

    buf = io.BytesIO()
    np.savez(buf, schema=np.array('hydroelastic_basis/1'))
    with zipfile.ZipFile(buf) as z:
        member = z.read('schema.npy')
    assert b"'shape': ()" in member
    for bad in (b"'shape': ,)", b"'shape': ((", b"'shape': (1,"):
        p = tmp_path / 'bad.npz'
        with zipfile.ZipFile(p, 'w') as z:     # a sound archive (CRCs) with a bad header
            z.writestr('schema.npy', member.replace(b"'shape': ()", bad))
        with pytest.raises(BasisError) as ei:
            load_basis(p)
        assert '\n' not in str(ei.value)

"""Basis-family files: CLI round trip, schema separation from single bases, refusals."""
from __future__ import annotations

import json
from pathlib import Path

from hydroelastic_ros.cli.modes import main
from hydroelastic_ros.io.errors import BasisError
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.family import (check_fractions, load_family, parse_fractions,
                                              require_range, save_family, SCHEMA)
from hydroelastic_ros.io.files.paths import CASE_A, shipped
import numpy as np
import pytest

DATA = Path(__file__).resolve().parent.parent.parent / 'data'
BODY = DATA / 'golden_body.yaml'      # small, with an off-axis ballast (coupled groups)


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp('family')
    rc = main([str(BODY), '-o', str(d / 'f.npz'), '--json', str(d / 'f.json'), '--plots',
               str(d / 'plots'), '--wetted-fractions', '0:1:5', '--free-surface', 'phi_zero',
               '--coordinate-modes', '12', '-q'])
    assert rc == 0
    return d


def _arrays(path):
    with np.load(path, allow_pickle=False) as d:
        return {k: d[k] for k in d.files}


def _write(path, arrays):
    with open(path, 'wb') as fh:
        np.savez(fh, **arrays)


def test_family_file_report_and_plot(run):
    f = load_family(run / 'f.npz')
    assert f.provenance['schema'] == SCHEMA and f.free_surface == 'phi_zero'
    np.testing.assert_array_equal(f.wetted_fraction, [0, 0.25, 0.5, 0.75, 1])
    assert f.n_coordinates == 6 + 4 * 12
    assert f.added_mass_q.shape == (5, f.n_coordinates, f.n_coordinates)
    assert f.wet_freq_hz.shape == (5, f.wet_names.size) and f.wet_names.size == 40
    assert np.all(np.diff(f.wetted_volume_m3) > 0) and f.wetted_volume_m3[0] == 0
    assert np.any(f.centre_of_gravity_m != 0)          # the ballast below the axis
    assert f.hydrodynamics is not None
    r = json.loads((run / 'f.json').read_text())
    assert r['schema'] == 'hydroelastic_family_report/1' and len(r['fractions']) == 5
    for fr in r['fractions']:
        assert len(fr['modes']) == 40 and len(fr['rigid_added_mass']['matrix']) == 6
    assert r['fractions'][0]['modes'][0]['ratio'] == pytest.approx(1.0, abs=1e-9)
    assert (run / 'plots' / 'family_frequencies.png').stat().st_size > 10_000


def test_every_array_is_finite(run):
    """Every numeric array of a written family is finite, the s = 0 row included."""
    a = _arrays(run / 'f.npz')
    bad = [k for k, v in a.items() if v.dtype.kind in 'fc' and not np.all(np.isfinite(v))]
    assert bad == []
    assert a['wetted_fraction'][0] == 0 and np.all(a['wet_ca'][0] == 0.0)
    assert np.all(a['wet_added_mass_kg'][0] == 0.0)
    assert np.all(a['wet_ca'][1:, a['wet_kind'] != 'torsion'] > 0)   # wetted: C_a > 0
    r = json.loads((run / 'f.json').read_text())      # the report: no C_a without fluid
    assert all(m['Ca'] is None for m in r['fractions'][0]['modes'])
    assert all(m['Ca'] is not None for fr in r['fractions'][1:] for m in fr['modes'])


def test_round_trip(run, tmp_path):
    f = load_family(run / 'f.npz')
    save_family(tmp_path / 'copy.npz', f)
    g = load_family(tmp_path / 'copy.npz')
    np.testing.assert_array_equal(g.added_mass_q, f.added_mass_q)
    np.testing.assert_array_equal(g.wet_ca, f.wet_ca)
    assert list(g.wet_names) == list(f.wet_names)


def test_interpolation_is_linear_and_bounded(run):
    f = load_family(run / 'f.npz')
    a0, r0 = f.at(0.5)
    np.testing.assert_array_equal(a0, f.added_mass_q[2])
    a, r = f.at(0.6)
    np.testing.assert_allclose(a, 0.6 * f.added_mass_q[2] + 0.4 * f.added_mass_q[3],
                               rtol=1e-12, atol=1e-12)
    assert np.linalg.eigvalsh(a).min() > -1e-9 * np.abs(a).max()
    np.testing.assert_array_equal(f.at(1.0)[1], f.rigid_added_mass[-1])
    with pytest.raises(BasisError, match='needs wetted fractions 1.2'):
        f.at(1.2)


def test_schemas_refuse_each_other(run):
    with pytest.raises(BasisError, match='basis family .*load_family'):
        load_basis(run / 'f.npz')
    with pytest.raises(BasisError, match='single basis .*not a basis family'):
        load_family(shipped(CASE_A))


@pytest.mark.parametrize('edit, match', [
    (lambda a: a.update(wetted_fraction=a['wetted_fraction'][::-1].copy()), 'increase'),
    (lambda a: a['added_mass_q'][0].__setitem__((6, 6), 1.0), 's = 0'),
    (lambda a: a['added_mass_q'][2].__setitem__((6, 7), 5.0), 'not symmetric'),
    (lambda a: a['wet_freq_hz'].__setitem__((1, 0), np.nan), 'non-finite'),
    (lambda a: a['wet_ca'].__setitem__((0, 0), np.nan), "'wet_ca' has non-finite values$"),
    (lambda a: a['wet_ca'].__setitem__((2, 3), np.inf), "'wet_ca' has non-finite values$"),
    (lambda a: a['wet_shapes_q'].__setitem__((3, 7, 0), 10.0), 'mass-normalised'),
    (lambda a: a.pop('stiffness_q'), 'missing array'),
])
def test_refuses_corrupt_family(run, tmp_path, edit, match):
    a = _arrays(run / 'f.npz')
    edit(a)
    p = tmp_path / 'bad.npz'
    _write(p, a)
    with pytest.raises(BasisError, match=match) as ex:
        load_family(p)
    assert '\n' not in str(ex.value)


def test_reads_the_nan_ca_row_of_earlier_releases_as_zero(run, tmp_path):
    # families written before C_a was defined at s = 0 hold NaN in that whole row (0/0)
    a = _arrays(run / 'f.npz')
    assert a['wetted_fraction'][0] == 0
    a['wet_ca'][0, :] = np.nan
    p = tmp_path / 'older.npz'
    _write(p, a)
    f = load_family(p)
    np.testing.assert_array_equal(f.wet_ca[0], 0.0)
    np.testing.assert_array_equal(f.wet_ca[1:], load_family(run / 'f.npz').wet_ca[1:])


def test_refuses_pickles(run, tmp_path):
    a = _arrays(run / 'f.npz')
    a['wet_names'] = np.array([object()] * a['wet_names'].size, dtype=object)
    p = tmp_path / 'pickled.npz'
    _write(p, a)
    with pytest.raises(BasisError):
        load_family(p)


def test_fraction_lists():
    np.testing.assert_array_equal(parse_fractions('0:1:5'), [0, 0.25, 0.5, 0.75, 1])
    assert parse_fractions('0:1:21')[10] == 0.5
    np.testing.assert_array_equal(parse_fractions(' 0, 0.3,1 '), [0, 0.3, 1])
    for bad, match in [('0,0.5,0.5,1', 'increase'), ('0,1.5', r'\[0, 1\]'),
                       ('0.2:1:3', 'start at 0'), ('0:0.9:3', 'end at 1'), ('0:1', 'a:b:n'),
                       ('0:1:x', 'a:b:n'), ('0:1:1', '2 <= n'), ('1', 'at least 2'),
                       ('0,0.001,1', 'below'), ('0,inf,1', 'finite')]:
        with pytest.raises(BasisError, match=match):
            parse_fractions(bad)
    with pytest.raises(BasisError):
        check_fractions([0.0, 1.0, 0.5])


def test_require_range(run):
    f = load_family(run / 'f.npz')
    require_range(f, 0.0, 1.0)
    with pytest.raises(BasisError, match='covers 0..1'):
        require_range(f, -0.1, 0.5)

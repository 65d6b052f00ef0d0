"""hydroelastic_modes end to end: basis, JSON report keys, tables, plots, overrides."""
from __future__ import annotations

import json
import os
from pathlib import Path
import stat
import subprocess
import sys

from hydroelastic_ros.cli.modes import main
from hydroelastic_ros.io.files.basis import load_basis
import pytest

DATA = Path(__file__).resolve().parent.parent / 'data'
BODY = DATA / 'golden_body.yaml'


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp('modes')
    rc = main([str(BODY), '-o', str(d / 'b.npz'), '--json', str(d / 'r.json'), '--plots',
               str(d / 'plots'), '-q'])
    assert rc == 0
    return d


def test_report_schema_and_keys(run):
    r = json.loads((run / 'r.json').read_text())
    assert r['schema'] == 'hydroelastic_report/1'
    for k in ('length_m', 'volume_m3', 'displaced_mass_kg', 'wetted_volume_m3',
              'wetted_displaced_mass_kg', 'structural_mass_kg'):
        assert isinstance(r['body'][k], float)
    am = r['added_mass']
    assert am['origin'] == 'structural_cg'
    assert am['dofs'] == ['surge', 'sway', 'heave', 'roll', 'pitch', 'yaw']
    assert len(am['matrix']) == 6 and all(len(row) == 6 for row in am['matrix'])
    assert am['Ca_transverse'] == pytest.approx(am['matrix'][1][1]
                                                / r['body']['wetted_displaced_mass_kg'])
    for k in ('Ca_axial', 'Ca_pitch'):
        assert 0 < am[k] < 1.5
    keys = {'name', 'kind', 'number', 'f_dry_hz', 'f_wet_hz', 'ratio', 'order_dry', 'order_wet',
            'generalized_mass_dry_kg', 'generalized_mass_wet_kg', 'Ca'}
    kinds = set()
    for m in r['modes']:
        assert keys <= set(m)
        kinds.add(m['kind'])
    assert kinds == {'rigid', 'bending_y', 'bending_z', 'axial', 'torsion'}
    orders = sorted(m['order_wet'] for m in r['modes'] if m['kind'] in ('bending_z', 'axial'))
    assert orders == list(range(1, len(orders) + 1))
    assert all(m['order_dry'] is None for m in r['modes'] if m['kind'] in ('bending_y', 'torsion'))


def test_basis_and_plots_written(run):
    b = load_basis(run / 'b.npz')
    assert b.n_modes > 0
    for f in ('mode_shapes.png', 'added_mass_distribution.png'):
        assert (run / 'plots' / f).stat().st_size > 10_000


def test_console_tables_and_progress(tmp_path):
    r = subprocess.run([sys.executable, '-m', 'hydroelastic_ros.cli.modes', str(BODY), '-o',
                        str(tmp_path / 'b.npz'), '--wetted-fraction', '0.6', '--free-surface',
                        'phi_zero', '--beam', 'timoshenko'], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert 'Table 1 form' in r.stdout and 'Table 2 form' in r.stdout
    assert 'bend_z_1' in r.stdout and 'rigid_sway' in r.stdout
    assert '[' in r.stderr and 'eigen solutions' in r.stderr      # progress lines
    b = load_basis(tmp_path / 'b.npz')
    assert b.wetted_fraction == 0.6 and b.free_surface == 'phi_zero'
    assert b.beam_model == 'timoshenko'


def test_fluid_only_body(tmp_path):
    p = tmp_path / 'hull.yaml'
    p.write_text('fluid: {density_kg_m3: 1000}\ngeometry:\n  segments:\n'
                 '    - {type: hemispherical_cap, radius_m: 0.5}\n'
                 '    - {type: hemispherical_cap, radius_m: 0.5}\n')
    assert main([str(p), '--json', str(tmp_path / 'r.json'), '-q']) == 0
    r = json.loads((tmp_path / 'r.json').read_text())
    assert r['body']['structural_mass_kg'] is None
    assert r['added_mass']['origin'] == 'centre_of_volume' and r['modes'] == []
    assert r['added_mass']['Ca_transverse'] == pytest.approx(0.5, rel=3e-3)


def test_refuses_to_overwrite_without_force(tmp_path):
    out = tmp_path / 'b.npz'
    out.write_bytes(b'x')
    assert main([str(BODY), '-o', str(out), '-q']) == 2
    assert out.read_bytes() == b'x'


@pytest.mark.parametrize('args,needle', [(['--wetted-fraction', '1.5'], 'wetted_fraction'),
                                         (['--panels', '3'], 'panels')])
def test_bad_overrides(tmp_path, capsys, args, needle):
    assert main([str(BODY), '-o', str(tmp_path / 'b.npz'), '-q', *args]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


def test_report_has_the_hydrodynamics_section_and_cg(run, tmp_path):
    r = json.loads((run / 'r.json').read_text())
    assert r['body']['centre_of_gravity_m'][2] < 0.0 and len(r['hydrodynamics']['fins']) == 4
    # the same body without the vehicle model: no section, the cg on the axis
    bare_text = BODY.read_text().split('\nhydrodynamics:')[0].replace(', z_m: -0.05', '')
    bare = tmp_path / 'bare.yaml'
    bare.write_text(bare_text)
    assert main([str(bare), '-o', str(tmp_path / 'bare.npz'), '--json',
                 str(tmp_path / 'bare.json'), '-q']) == 0
    r = json.loads((tmp_path / 'bare.json').read_text())
    assert 'hydrodynamics' not in r and r['body']['centre_of_gravity_m'] == [0.0, 0.0, 0.0]
    body = tmp_path / 'b.yaml'
    body.write_text(bare_text + '\nhydrodynamics:\n  axial_cd: 0.2\n')
    assert main([str(body), '-o', str(tmp_path / 'b.npz'), '--json', str(tmp_path / 'r.json'),
                 '-q']) == 0
    h = json.loads((tmp_path / 'r.json').read_text())['hydrodynamics']
    assert h['axial_cd'] == 0.2 and h['provenance']['axial_cd'] == 'given'
    assert h['provenance']['strip_cdc'].startswith('default: ')
    assert h['X_uu_kg_m'] < 0 and h['Y_vv_hull_kg_m'] < 0 and h['fins'] == []
    assert load_basis(tmp_path / 'b.npz').hydrodynamics.axial_cd == 0.2


@pytest.mark.parametrize('mask', [0o022, 0o002])
def test_written_files_follow_the_umask(tmp_path, mask):
    """Basis, family and reports get mode 0o666 less the umask, as open() gives (not 0o600)."""
    old = os.umask(mask)
    try:
        assert main([str(BODY), '-o', str(tmp_path / 'b.npz'), '--json',
                     str(tmp_path / 'b.json'), '-q']) == 0
        assert main([str(BODY), '-o', str(tmp_path / 'f.npz'), '--json',
                     str(tmp_path / 'f.json'), '--wetted-fractions', '0:1:3',
                     '--coordinate-modes', '4', '-q']) == 0
    finally:
        os.umask(old)
    names = ['b.json', 'b.npz', 'f.json', 'f.npz']
    assert sorted(os.listdir(tmp_path)) == names            # no temporary file left behind
    modes = {n: oct(stat.S_IMODE((tmp_path / n).stat().st_mode)) for n in names}
    assert modes == {n: oct(0o666 & ~mask) for n in names}

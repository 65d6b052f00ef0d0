"""
hydroelastic_modes on a corpus of bad inputs: one line on stderr, status 2, no traceback.

Each case is refused before any solve (the base body is small anyway), so the corpus runs
in-process in well under a second per case; two cases also run in a subprocess to prove the
real exit status and the absence of a traceback. An existing output is never touched.
"""
from __future__ import annotations

import math
import subprocess
import sys

from hydroelastic_ros.cli.modes import main
from hydroelastic_ros.io.command_line import MAX_ERROR_LINE, one_line
import pytest

STRUCTURE = {
    'youngs_modulus_pa': '9.8e9', 'poisson_ratio': '0.3', 'wall_thickness_m': '0.005',
    'mass_per_length_kg_m': '50.0',
}
SEGMENTS = ('\n  segments:\n    - {type: flat_end, radius_m: 0.25}\n'
            '    - {type: cylinder, length_m: 3.1, radius_m: 0.25}\n'
            '    - {type: cone, length_m: 0.2, radius_end_m: 0.0}')


def body(*, fluid='{density_kg_m3: 1000.0}', geometry=SEGMENTS, structure=None, extra='',
         immersion=None, mesh='{elements: 16, panels: 64}', name='corpus') -> str:
    """YAML text of the small base body with the given parts replaced."""
    st = dict(STRUCTURE)
    st.update(structure or {})
    lines = [f'name: {name}', f'fluid: {fluid}', f'geometry: {geometry}', 'structure:']
    lines += [f'  {k}: {v}' for k, v in st.items() if v is not None]
    if immersion:
        lines.append(f'immersion: {immersion}')
    lines.append(f'mesh: {mesh}')
    return '\n'.join(lines) + '\n' + extra


def points(pts) -> str:
    return '\n  points: [' + ', '.join(f'[{x!r}, {r!r}]' for x, r in pts) + ']'


def zigzag(n: int) -> list:
    return [(0.0, 0.0)] + [(0.01 * i, 0.2 + 0.05 * (i % 2)) for i in range(n)] + [(0.01 * n, 0.0)]


def alias_bomb() -> str:
    lines = ['a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]']
    for i in range(1, 9):
        ref = ', '.join([f'*a{i - 1}'] * 9)
        lines.append(f'a{i}: &a{i} [{ref}]')
    return '\n'.join(lines) + '\nname: *a8\n'


def hydro(section: str) -> str:
    """YAML of a hydrodynamics section (indented mapping text) appended to the base body."""
    return 'hydrodynamics:\n' + section


FIN = '{x_m: 0.2, roll_deg: 0, area_m2: 0.05}'

CASES = {
    # hydrodynamics section and eccentric masses
    'hydro_fin_beyond_nose': body(extra=hydro('  fins: [{x_m: 3.5, roll_deg: 0, '
                                              'area_m2: 0.05}]\n')),
    'hydro_fin_behind_tail': body(extra=hydro('  fins: [{x_m: -0.1, roll_deg: 0, '
                                              'area_m2: 0.05}]\n')),
    'hydro_negative_axial_cd': body(extra=hydro('  axial_cd: -0.1\n')),
    'hydro_nan_cdc': body(extra=hydro('  crossflow_cdc: .nan\n')),
    'hydro_negative_tabulated_cdc': body(extra=hydro('  crossflow_cdc: [[0, 1.0], '
                                                     '[3.3, -1.0]]\n')),
    'hydro_inf_lift': body(extra=hydro('  hull_lift_coefficient: .inf\n')),
    'hydro_cdc_table_outside_hull': body(extra=hydro('  crossflow_cdc: [[100, 0.8], '
                                                     '[200, 0.9]]\n')),
    'hydro_fin_zero_area': body(extra=hydro('  fins: [{x_m: 0.2, roll_deg: 0, '
                                            'area_m2: 0}]\n')),
    'hydro_fin_stall_90': body(extra=hydro('  fins: [{x_m: 0.2, roll_deg: 0, area_m2: 0.05, '
                                           'stall_deg: 90}]\n')),
    'hydro_fin_missing_area': body(extra=hydro('  fins: [{x_m: 0.2, roll_deg: 0}]\n')),
    'hydro_fin_span_and_ar': body(extra=hydro('  fins: [{x_m: 0.2, roll_deg: 0, area_m2: 0.05, '
                                              'span_m: 0.2, aspect_ratio: 1}]\n')),
    'hydro_fins_same_name': body(extra=hydro(f'  fins: [{FIN}, {FIN}]\n'.replace(
        'x_m', 'name: a, x_m'))),
    'hydro_unknown_key': body(extra=hydro('  drag: 0.2\n')),
    'hydro_negative_speed': body(extra=hydro('  reference_speed_m_s: -2\n')),
    'hydro_not_mapping': body(extra='hydrodynamics: [1, 2]\n'),
    'lumped_z_outside_hull': body(structure={'lumped_masses': '[{x_m: 1.0, mass_kg: 5, '
                                             'z_m: -0.3}]'}),
    'lumped_z_nan': body(structure={'lumped_masses': '[{x_m: 1.0, mass_kg: 5, z_m: .nan}]'}),
    'myring_offset_too_long': body(geometry='\n  myring: {nose_length_m: 0.2, '
                                   'midbody_length_m: 1, tail_length_m: 0.5, diameter_m: 0.2, '
                                   'nose_offset_m: 0.3}'),
    'myring_tail_angle_85': body(geometry='\n  myring: {nose_length_m: 0.2, '
                                 'midbody_length_m: 1, tail_length_m: 0.5, '
                                 'diameter_m: 0.2, tail_angle_deg: 85}'),
    'myring_and_segments': body(geometry=SEGMENTS + '\n  myring: {nose_length_m: 0.2, '
                                'midbody_length_m: 1, tail_length_m: 0.5, diameter_m: 0.2}'),
    # structure: non-physical numbers
    'zero_mass': body(structure={'mass_per_length_kg_m': '0.0'}),
    'negative_mass': body(structure={'mass_per_length_kg_m': '-5'}),
    'mass_1e300': body(structure={'mass_per_length_kg_m': '1e300'}),
    'tabulated_mass_zero': body(structure={'mass_per_length_kg_m': '[[0, 0.0], [3.3, 0.0]]'}),
    'tabulated_x_decreasing': body(structure={'mass_per_length_kg_m': '[[1, 5], [0, 5]]'}),
    'wall_1e-300': body(structure={'wall_thickness_m': '1e-300'}),
    'wall_zero': body(structure={'wall_thickness_m': '0'}),
    'kappa_1e-300': body(structure={'shear_coefficient': '1e-300', 'model': 'timoshenko'}),
    'kappa_2': body(structure={'shear_coefficient': '2.0'}),
    'youngs_zero': body(structure={'youngs_modulus_pa': '0'}),
    'youngs_1e30': body(structure={'youngs_modulus_pa': '1e30'}),
    'poisson_0.6': body(structure={'poisson_ratio': '0.6'}),
    'shear_modulus_1e-300': body(structure={'poisson_ratio': None,
                                            'shear_modulus_pa': '1e-300'}),
    'section_ei_1e-300': body(structure={'wall_thickness_m': None, 'section':
                                         '{EI_Nm2: 1e-300, EA_N: 1e9, GJ_Nm2: 1e6}'}),
    'section_missing_gj': body(structure={'wall_thickness_m': None,
                                          'section': '{EI_Nm2: 1e6, EA_N: 1e9}'}),
    'lumped_outside': body(structure={'lumped_masses': '[{x_m: 9.0, mass_kg: 1.0}]'}),
    'lumped_1e300': body(structure={'lumped_masses': '[{x_m: 1.0, mass_kg: 1e300}]'}),
    # fluid
    'density_1e308': body(fluid='{density_kg_m3: 1e308}'),
    'density_zero': body(fluid='{density_kg_m3: 0}'),
    'density_text': body(fluid='{density_kg_m3: water}'),
    'density_nan': body(fluid='{density_kg_m3: .nan}'),
    'density_inf': body(fluid='{density_kg_m3: .inf}'),
    'density_400_digits': body(fluid='{density_kg_m3: ' + '9' * 400 + '}'),
    'density_5000_digits': body(fluid='{density_kg_m3: ' + '9' * 5000 + '}'),
    'density_huge_list': body(fluid='{density_kg_m3: [' + ', '.join(['1'] * 100_000) + ']}'),
    # immersion
    'wetted_1e-9': body(immersion='{wetted_fraction: 1e-9}'),
    'wetted_1e-4_phi_zero': body(immersion='{wetted_fraction: 1e-4, free_surface: phi_zero}'),
    'wetted_zero': body(immersion='{wetted_fraction: 0}'),
    'wetted_1.5': body(immersion='{wetted_fraction: 1.5}'),
    'free_surface_bogus': body(immersion='{free_surface: bogus}'),
    # geometry
    'meridian_on_axis': body(geometry=points([(0, 0), (1, 0), (2, 0)])),
    'meridian_folded': body(geometry=points(
        [(0, 0), (0, 1), (1, 1), (1, .2), (1, .8), (2, .5), (2, 0)])),
    'meridian_double_wall': body(geometry=points(
        [(0, 0), (0, 1), (1, 1), (1, 0), (1, .5), (2, .5), (2, 0)])),
    'meridian_touches_axis': body(geometry=points(
        [(0, 0), (0, .3), (1, .3), (1.5, 0), (2, .3), (3, 0)])),
    'meridian_x_decreasing': body(geometry=points([(0, 0), (1, .3), (0.5, .3), (2, 0)])),
    'meridian_one_point': body(geometry=points([(0, 0)])),
    'meridian_triples': body(geometry='\n  points: [[0, 0, 1], [1, 1, 1]]'),
    'meridian_not_a_list': body(geometry='\n  points: 7'),
    'meridian_zero_length': body(geometry=points([(1, 0), (1, .5)])),
    'meridian_too_many_corners': body(geometry=points(zigzag(200))),
    'segments_axis_inside': body(geometry='\n  segments:\n    - {type: flat_end, radius_m: 0.25}'
                                 '\n    - {type: cylinder, length_m: 1, radius_m: 0.25}'
                                 '\n    - {type: flat_end}'
                                 '\n    - {type: cylinder, length_m: 1, radius_m: 0.25}'),
    'cone_axis_to_axis': body(geometry='\n  segments:\n    - {type: cone, length_m: 1, '
                              'radius_end_m: 0}'),
    'nose_cap_mismatch': body(geometry='\n  segments:\n    - {type: flat_end, radius_m: 0.25}'
                              '\n    - {type: cylinder, length_m: 1, radius_m: 0.25}'
                              '\n    - {type: hemispherical_cap, radius_m: 0.5}'),
    'segment_radius_1e-300': body(geometry='\n  segments:'
                                  '\n    - {type: flat_end, radius_m: 1e-300}'
                                  '\n    - {type: cylinder, length_m: 1, radius_m: 1e-300}'),
    # mesh
    'documented_maximum_mesh': body(mesh='{elements: 2000, panels: 8000}'),
    'elements_1': body(mesh='{elements: 1}'),
    'panels_1e6': body(mesh='{panels: 1000000}'),
    'panels_fractional': body(mesh='{panels: 20.5}'),
    # YAML and file level
    'nested_yaml': 'name: ' + '[' * 5000 + ']' * 5000 + '\n',
    'alias_bomb_in_name': alias_bomb(),
    'recursive_alias_name': 'name: &a [*a]\n' + body().split('\n', 1)[1],
    'duplicate_key': body() + 'name: again\n',
    'duplicate_nested_key': body(fluid='{density_kg_m3: 1000.0, density_kg_m3: 1025.0}'),
    'name_10k_chars': body(name='x' * 10_000),
    'unknown_top_key': body() + 'colour: red\n',
    'missing_fluid': body().replace('fluid: {density_kg_m3: 1000.0}\n', ''),
    'empty_file': '',
    'malformed_yaml': 'fluid: {density_kg_m3: [1000\n',
    'tab_indent': 'fluid:\n\tdensity_kg_m3: 1000\n',
    'top_level_list': '- 1\n- 2\n',
    'binary_tag': body() + 'extra: !!python/object:os.system [ls]\n',
}

ARGS = {
    'cli_panels_10': ['--panels', '10'],
    'cli_wetted_zero': ['--wetted-fraction', '0'],
    'cli_panels_not_int': ['--panels', 'abc'],
    'cli_unknown_option': ['--colour', 'red'],
    # basis family (--wetted-fractions)
    'cli_fractions_decreasing': ['--wetted-fractions', '0,0.5,0.4,1'],
    'cli_fractions_repeated': ['--wetted-fractions', '0,0.5,0.5,1'],
    'cli_fractions_above_one': ['--wetted-fractions', '0,0.5,1.2'],
    'cli_fractions_negative': ['--wetted-fractions=-0.1,0.5,1'],
    'cli_fractions_no_zero': ['--wetted-fractions', '0.2:1:5'],
    'cli_fractions_no_one': ['--wetted-fractions', '0:0.9:5'],
    'cli_fractions_two_fields': ['--wetted-fractions', '0:1'],
    'cli_fractions_letters': ['--wetted-fractions', 'a:b:n'],
    'cli_fractions_fractional_n': ['--wetted-fractions', '0:1:2.5'],
    'cli_fractions_single': ['--wetted-fractions', '0'],
    'cli_fractions_below_one_percent': ['--wetted-fractions', '0,0.005,1'],
    'cli_fractions_nan': ['--wetted-fractions', '0,nan,1'],
    'cli_fractions_empty_item': ['--wetted-fractions', '0,,1'],
    'cli_fractions_and_fraction': ['--wetted-fractions', '0:1:3', '--wetted-fraction', '0.5'],
    'cli_coordinate_modes_alone': ['--coordinate-modes', '8'],
    'cli_coordinate_modes_too_many': ['--wetted-fractions', '0:1:3', '--coordinate-modes', '17'],
}


def _check(rc: int, err: str) -> None:
    lines = err.strip('\n').split('\n')
    assert rc == 2, err
    assert len(lines) == 1 and lines[0], err[:400]
    assert len(lines[0]) <= MAX_ERROR_LINE, lines[0][:400]
    assert 'Traceback' not in err


@pytest.mark.parametrize('name', sorted(CASES))
def test_bad_body_is_one_line_status_2(name, tmp_path, capsys):
    src = tmp_path / f'{name}.yaml'
    src.write_text(CASES[name], encoding='utf-8')
    out = tmp_path / 'basis.npz'
    out.write_bytes(b'precious')          # an existing output survives a failed --force run
    rc = main([str(src), '-o', str(out), '--force', '-q'])
    _check(rc, capsys.readouterr().err)
    assert out.read_bytes() == b'precious'


@pytest.mark.parametrize('name', sorted(ARGS))
def test_bad_arguments_are_one_line_status_2(name, tmp_path, capsys):
    src = tmp_path / 'ok.yaml'
    src.write_text(body(), encoding='utf-8')
    with pytest.raises(SystemExit) as ex:
        rc = main([str(src), '-o', str(tmp_path / 'b.npz'), '-q', *ARGS[name]])
        raise SystemExit(rc)
    _check(ex.value.code, capsys.readouterr().err)
    assert not (tmp_path / 'b.npz').exists()


@pytest.mark.parametrize('name', ['cli_fractions_decreasing', 'cli_fractions_no_one'])
def test_bad_family_keeps_existing_output(name, tmp_path, capsys):
    src = tmp_path / 'ok.yaml'
    src.write_text(body(), encoding='utf-8')
    out = tmp_path / 'family.npz'
    out.write_bytes(b'precious')
    rc = main([str(src), '-o', str(out), '--force', '-q', *ARGS[name]])
    _check(rc, capsys.readouterr().err)
    assert out.read_bytes() == b'precious'


@pytest.mark.parametrize('kind', ['missing', 'directory', 'not_utf8', 'exists_no_force'])
def test_bad_files(kind, tmp_path, capsys):
    src = tmp_path / 'body.yaml'
    out = tmp_path / 'b.npz'
    if kind == 'directory':
        src.mkdir()
    elif kind == 'not_utf8':
        src.write_bytes(b'name: \xff\xfe\n')
    elif kind == 'exists_no_force':
        src.write_text(body(), encoding='utf-8')
        out.write_bytes(b'precious')
    rc = main([str(src), '-o', str(out), '-q'])
    _check(rc, capsys.readouterr().err)
    assert not out.exists() or out.read_bytes() == b'precious'


def test_corpus_size():
    assert len(CASES) + len(ARGS) >= 40


@pytest.mark.parametrize('name', ['alias_bomb_in_name', 'meridian_double_wall',
                                  'cli_fractions_letters'])
def test_subprocess_exit_status_and_no_traceback(name, tmp_path):
    src = tmp_path / f'{name}.yaml'
    src.write_text(CASES.get(name, body()), encoding='utf-8')
    r = subprocess.run([sys.executable, '-m', 'hydroelastic_ros.cli.modes', str(src), '-o',
                        str(tmp_path / 'b.npz'), '-q', *ARGS.get(name, [])],
                       capture_output=True, text=True, timeout=120)
    _check(r.returncode, r.stderr)
    assert r.stdout == ''
    assert not (tmp_path / 'b.npz').exists()


def test_one_line_cuts_and_flattens():
    assert one_line('a\nb\tc') == 'a b c'
    long = one_line('x' * 39_000_000)
    assert len(long) == MAX_ERROR_LINE and long.endswith('...')
    assert one_line('short') == 'short'


def test_valid_dense_meridian_still_runs(tmp_path, capsys):
    """The refusals are not too eager: a 2,000-point tabulated spheroid solves (exit 0)."""
    t = [math.pi * (1 - i / 1999) for i in range(2000)]
    pts = [(1.6 * math.cos(v), 0.25 * math.sin(v)) for v in t]
    src = tmp_path / 'dense.yaml'
    src.write_text(body(geometry=points(pts)), encoding='utf-8')
    assert main([str(src), '-o', str(tmp_path / 'b.npz'), '-q']) == 0, capsys.readouterr().err

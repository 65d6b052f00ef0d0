"""Body YAML: valid forms parse; each invalid form is one line naming key and value, exit 2."""
from __future__ import annotations

import math
import subprocess
import sys

from hydroelastic_ros.io.errors import BodyError
from hydroelastic_ros.io.files.body import parse_body
import numpy as np
import pytest

BASE = """
fluid: {density_kg_m3: 1000.0}
geometry:
  segments:
    - {type: flat_end, radius_m: 0.25}
    - {type: cylinder, length_m: 3.1, radius_m: 0.25}
    - {type: cone, length_m: 0.2, radius_end_m: 0.0}
structure:
  youngs_modulus_pa: 9.8e9
  poisson_ratio: 0.3
  wall_thickness_m: 0.005
  mass_per_length_kg_m: [[0.0, 250.0], [3.3, 120.0]]
  lumped_masses: [{x_m: 0.4, mass_kg: 20.0}]
"""


def test_segments_volume_and_immersion_defaults():
    b = parse_body(BASE)
    R, Lc, h = 0.25, 3.1, 0.2
    assert b.meridian.volume() == pytest.approx(math.pi * R * R * (Lc + h / 3), rel=1e-12)
    assert b.meridian.length == pytest.approx(3.3)
    assert b.wetted_fraction == 1.0 and b.free_surface == 'none' and b.x_waterline is None
    assert b.structure.model == 'euler'
    assert b.structure.shear_modulus_pa == pytest.approx(9.8e9 / 2.6)
    assert b.structure.mass_per_length_kg_m(1.65) == pytest.approx(185.0)


def test_points_and_caps():
    b = parse_body("""
fluid: {density_kg_m3: 1025}
geometry:
  points: [[0.0, 0.1], [1.0, 0.1], [1.2, 0.0]]
""")
    assert b.structure is None and b.meridian.closed
    c = parse_body("""
fluid: {density_kg_m3: 1025}
geometry:
  segments:
    - {type: hemispherical_cap, radius_m: 0.1}
    - {type: cylinder, length_m: 1.0, radius_m: 0.1}
    - {type: ellipsoidal_cap, length_m: 0.3, radius_m: 0.1}
immersion: {wetted_fraction: 0.5, free_surface: phi_zero}
""")
    V = math.pi * 0.01 * 1.0 + 2 / 3 * math.pi * 0.001 + 2 / 3 * math.pi * 0.01 * 0.3
    assert c.meridian.volume() == pytest.approx(V, rel=1e-9)
    assert c.x_waterline == pytest.approx(0.7)


BAD = [
    ('geometry:\n  segments:\n    - {type: cylinder, length_m: 1.0, radius_m: -0.2}',
     'radius_m', '-0.2'),
    ('geometry:\n  points: [[0.0, 0.1], [1.0, 0.1], [0.5, 0.0]]', 'points[2][0]', '0.5'),
    ('geometry:\n  points: [[1.0, 0.0], [1.0, 0.1]]', 'zero length', '1.0'),
    ('geometry:\n  segments:\n    - {type: cylinder, length_m: .nan, radius_m: 0.2}',
     'length_m', 'nan'),
    ('geometry:\n  segments:\n    - {type: cylinder, length_m: 1.0, radius: 0.2}',
     'radius', 'unknown key'),
    ('geometry:\n  segments:\n    - {type: cylinder, length_m: 1.0}', 'radius_m', 'missing'),
    ('geometry:\n  segments:\n    - {type: sphere, radius_m: 1.0}', 'type', 'sphere'),
    ('geometry:\n  points: [[0.0, -0.1], [1.0, 0.1]]', 'points[0][1]', '-0.1'),
]


@pytest.mark.parametrize('geometry,key,value', BAD)
def test_invalid_geometry_names_key_and_value(geometry, key, value):
    text = 'fluid: {density_kg_m3: 1000.0}\n' + geometry + '\n'
    with pytest.raises(BodyError) as err:
        parse_body(text)
    msg = str(err.value)
    assert '\n' not in msg and key in msg and value in msg


@pytest.mark.parametrize('edit,key', [
    (('density_kg_m3: 1000.0', 'density_kg_m3: -5'), 'density_kg_m3'),
    (('poisson_ratio: 0.3', 'poisson_ratio: 0.7'), 'poisson_ratio'),
    (('wall_thickness_m: 0.005', 'wall_thickness_m: .inf'), 'wall_thickness_m'),
    (('x_m: 0.4', 'x_m: 7.0'), 'lumped_masses[0].x_m'),
    (('structure:', 'structur:'), 'structur'),
    (('fluid: {density_kg_m3: 1000.0}', ''), 'fluid'),
])
def test_invalid_structure_and_top_level(edit, key):
    with pytest.raises(BodyError) as err:
        parse_body(BASE.replace(*edit))
    assert key in str(err.value) and '\n' not in str(err.value)


def test_immersion_validation():
    with pytest.raises(BodyError, match='wetted_fraction'):
        parse_body(BASE + 'immersion: {wetted_fraction: 0.0}\n')
    with pytest.raises(BodyError, match='free_surface'):
        parse_body(BASE + 'immersion: {free_surface: rigid}\n')


def test_malformed_yaml():
    with pytest.raises(BodyError, match='malformed YAML'):
        parse_body('fluid: {density_kg_m3: [1000\n')


def test_cli_exit_2_one_line_no_traceback(tmp_path):
    p = tmp_path / 'bad.yaml'
    p.write_text(BASE.replace('radius_m: 0.25}', 'radius_m: -0.25}', 1))
    r = subprocess.run([sys.executable, '-m', 'hydroelastic_ros.cli.modes', str(p), '-o',
                        str(tmp_path / 'b.npz')], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in r.stderr and 'radius_m' in lines[0]
    assert not (tmp_path / 'b.npz').exists()
    r = subprocess.run([sys.executable, '-m', 'hydroelastic_ros.cli.modes',
                        str(tmp_path / 'missing.yaml'), '-o', str(tmp_path / 'b.npz')],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and 'no such body file' in r.stderr


def test_tabulated_mass_is_piecewise_linear():
    b = parse_body(BASE)
    m = b.structure.mass_per_length_kg_m
    assert np.allclose(m(np.array([-1.0, 0.0, 3.3, 9.0])), [250, 250, 120, 120])


# ------------------------------------------------------------------ any meridian
def _lamb(a, b):
    e = math.sqrt(1 - (b / a) ** 2)
    L = math.log((1 + e) / (1 - e))
    a0 = 2 * (1 - e * e) / e ** 3 * (0.5 * L - e)
    b0 = 1 / e ** 2 - (1 - e * e) / (2 * e ** 3) * L
    kp = e ** 4 * (b0 - a0) / ((2 - e * e) * (2 * e * e - (2 - e * e) * (b0 - a0)))
    return a0 / (2 - a0), b0 / (2 - b0), kp


@pytest.mark.parametrize('n', [400, 20_000])
def test_points_spheroid_at_default_panels_matches_lamb(n):
    """
    Check a tabulated prolate spheroid against Lamb's coefficients.

    The spheroid (L/D 5) is given as n ``points:`` at the default 320 panels; k1, k2 and
    k' must lie within 0.2 %. The end radii are 1e-17, as in a CAD export.
    """
    from hydroelastic_ros.core.modal.added_mass import rigid_added_mass
    from hydroelastic_ros.io.files.build import fluid_problem
    a, b, rho = 2.0, 0.4, 1000.0
    t = np.linspace(math.pi, 0.0, n)
    pts = ', '.join(f'[{a * math.cos(v)!r}, {abs(b * math.sin(v))!r}]' for v in t)
    body = parse_body(f'fluid: {{density_kg_m3: {rho}}}\ngeometry:\n  points: [{pts}]\n')
    assert body.panels == 320 and len(body.meridian.segments) == 1
    A = rigid_added_mass(fluid_problem(body), n_panels=body.panels, origin_x=0.0)
    V = 4 / 3 * math.pi * a * b * b
    k1, k2, kp = _lamb(a, b)
    assert A[0, 0] / (rho * V) == pytest.approx(k1, rel=2e-3)
    assert A[2, 2] / (rho * V) == pytest.approx(k2, rel=2e-3)
    assert A[4, 4] / (rho * V * (a * a + b * b) / 5) == pytest.approx(kp, rel=2e-3)


@pytest.mark.parametrize('text, needle', [
    ('fluid: {density_kg_m3: 1e308}', 'density_kg_m3: expected 0.1..25000'),
    ('structure: {youngs_modulus_pa: 1e30}', 'youngs_modulus_pa: expected'),
    ('structure: {mass_per_length_kg_m: 1e300}', 'mass_per_length_kg_m: expected'),
    ('structure: {mass_per_length_kg_m: 0}', 'mass_per_length_kg_m: expected'),
    ('structure: {wall_thickness_m: 1e-300}', 'wall_thickness_m: expected'),
    ('structure: {shear_coefficient: 1e-300}', 'shear_coefficient: expected 0.1..1'),
    ('immersion: {wetted_fraction: 1e-9}', 'wetted_fraction: expected 0.01..1'),
])
def test_physical_bounds(text, needle):
    import yaml
    doc = yaml.safe_load(BASE)
    for k, v in yaml.safe_load(text).items():
        doc.setdefault(k, {}).update(v)
    with pytest.raises(BodyError, match=needle):
        parse_body(yaml.safe_dump(doc))


def test_check_solvable_refuses_beyond_memory_budget(monkeypatch):
    from hydroelastic_ros.core.modal.bem import ASSEMBLY_BYTES_PER_PAIR
    from hydroelastic_ros.core.modal.wet_modes import solve_memory_bytes
    from hydroelastic_ros.io.files import build
    body = parse_body(BASE + 'mesh: {elements: 20, panels: 400}\n')
    n = build.beam_model(body).nodes_x.size
    need = solve_memory_bytes(n, 400)
    assert need == ASSEMBLY_BYTES_PER_PAIR * 400 ** 2 + 8 * 8 * (6 * n) ** 2
    monkeypatch.setattr(build, 'memory_budget_bytes', lambda: need - 1)
    with pytest.raises(BodyError, match=r'need about 0\.1\d* GB, more than the budget'):
        build.check_solvable(body)
    monkeypatch.setattr(build, 'memory_budget_bytes', lambda: need)
    problem, beam = build.check_solvable(body)
    assert beam.nodes_x.size == n
    assert 0 < build.memory_budget_bytes() <= build.MEMORY_CAP_BYTES


def test_hydrodynamics_section_optional_and_parsed():
    assert parse_body(BASE).hydrodynamics is None
    b = parse_body(BASE + 'hydrodynamics:\n  crossflow_cdc: [[0, 0.8], [3.3, 0.5]]\n'
                   '  fins: [{name: top, x_m: 0.2, roll_deg: 90, area_m2: 0.05}]\n')
    h = b.hydrodynamics
    assert h.axial_cd is None and h.crossflow_cdc(1.65) == pytest.approx(0.65)
    assert h.fins[0].name == 'top' and h.fins[0].span_m is None
    assert parse_body(BASE + 'hydrodynamics:\n').hydrodynamics.fins == ()


@pytest.mark.parametrize('table, lo, hi', [('[[100, 0.8], [200, 0.9]]', '100', '200'),
                                           ('[[-5, 0.8], [-1, 0.9]]', '-5', '-1'),
                                           ('[[3.31, 0.8]]', '3.31', '3.31')])
def test_crossflow_table_outside_the_hull_is_refused(table, lo, hi):
    """A table wholly fore or aft of the 3.3 m hull would give it one end value: refused."""
    with pytest.raises(BodyError) as ex:
        parse_body(BASE + f'hydrodynamics:\n  crossflow_cdc: {table}\n', source='b.yaml')
    assert str(ex.value) == (f'b.yaml.hydrodynamics.crossflow_cdc: stations x = {lo}..{hi} '
                             f'm lie outside the hull [0, 3.3] m (body x); expected a table '
                             f'overlapping it')


@pytest.mark.parametrize('table, at_tail, at_nose', [
    ('[[-1, 0.8], [1, 1.0]]', 0.9, 1.0),       # overlaps the tail end only
    ('[[3.3, 0.7], [9, 0.9]]', 0.7, 0.7),      # touches the nose
    ('0.6', 0.6, 0.6),                          # a constant has no stations
])
def test_crossflow_table_overlapping_the_hull_is_accepted(table, at_tail, at_nose):
    h = parse_body(BASE + f'hydrodynamics:\n  crossflow_cdc: {table}\n').hydrodynamics
    assert h.crossflow_cdc(0.0) == pytest.approx(at_tail)
    assert h.crossflow_cdc(3.3) == pytest.approx(at_nose)


def test_fin_unknown_key_lists_each_allowed_key_once():
    from hydroelastic_ros.io.files.body import _FIN_KEYS
    with pytest.raises(BodyError) as ex:
        parse_body(BASE + 'hydrodynamics:\n  fins: [{x_m: 0.2, roll_deg: 0, area_m2: 0.05, '
                   'chord: 1}]\n', source='b.yaml')
    head, allowed = str(ex.value).split(' (allowed: ')
    assert head == 'b.yaml.hydrodynamics.fins[0].chord: unknown key'
    keys = allowed.rstrip(')').split(', ')
    assert keys == ['x_m', 'roll_deg', 'area_m2'] + [k for k in _FIN_KEYS if k not in
                                                     ('x_m', 'roll_deg', 'area_m2')]
    assert len(keys) == len(set(keys)) == len(_FIN_KEYS)


def test_lumped_mass_z_and_myring_geometry():
    b = parse_body(BASE.replace('{x_m: 0.4, mass_kg: 20.0}', '{x_m: 0.4, mass_kg: 20.0, '
                                'z_m: -0.2}'))
    assert b.structure.lumped_masses[0].z_m == -0.2
    segments = """  segments:
    - {type: flat_end, radius_m: 0.25}
    - {type: cylinder, length_m: 3.1, radius_m: 0.25}
    - {type: cone, length_m: 0.2, radius_end_m: 0.0}"""
    myring = """  myring: {nose_length_m: 0.5, midbody_length_m: 2.0, tail_length_m: 0.8,
           diameter_m: 0.5, tail_angle_deg: 20}"""
    m = parse_body(BASE.replace(segments, myring)).meridian
    assert m.length == pytest.approx(3.3) and m.max_radius == pytest.approx(0.25)

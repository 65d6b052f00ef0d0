"""
The shipped vehicles: trim, metacentric height, fin sizing, and REMUS 100 against Prestero.

Prestero (2001), MSc thesis MIT/WHOI: X_uu = -1.62 kg/m, Y_vv = -131 kg/m, z_G = 0.0196 m.
"""
from __future__ import annotations

from pathlib import Path

from hydroelastic_ros.cli.modes import main as modes_main
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.body import parse_body
from hydroelastic_ros.io.files.build import beam_nodes, resolve_hydrodynamics
from hydroelastic_ros.io.files.paths import shipped
import numpy as np
import pytest

CONFIG = Path(__file__).resolve().parent.parent.parent.parent / 'config'
XUU_PRESTERO, YVV_PRESTERO = -1.62, -131.0


def x_uu(h) -> float:
    return -0.5 * h.density_kg_m3 * h.axial_cd * h.axial_area_m2


def y_vv(h) -> float:
    return -0.5 * h.density_kg_m3 * float(np.sum(h.strip_cdc * h.strip_diameter_m
                                                 * h.strip_length_m))


def pitch_yaw_moments(b):
    """Return per unit u² α, about the cg: Munk, hull lift, fins (pitch), fins (yaw)."""
    h, A = b.hydrodynamics, b.rigid_added_mass
    q = 0.5 * h.density_kg_m3
    munk = A[2, 2] - A[0, 0]
    hull = q * h.hull_lift_coefficient * h.hull_lift_area_m2 * -h.hull_lift_x_m
    phi = np.radians([f.roll_deg for f in h.fins])
    per = np.array([q * f.area_m2 * f.lift_slope_per_rad * -f.x_m for f in h.fins])
    return munk, hull, float(per @ np.cos(phi) ** 2), float(per @ np.sin(phi) ** 2)


def test_demo_vehicle_is_neutral_level_and_has_its_gm():
    b = load_basis(shipped('demo_vehicle.npz'))
    assert b.mass_kg == pytest.approx(b.displaced_mass_kg, rel=1e-8)          # W = B
    assert abs(b.centre_of_buoyancy_m[0] - b.centre_of_gravity_m[0]) < 1e-6   # level trim
    gm = b.centre_of_buoyancy_m[2] - b.centre_of_gravity_m[2]
    assert gm == pytest.approx(0.0085, abs=5e-5)            # 1.7 % of the 0.5 m diameter
    assert b.provenance['schema'] == 'hydroelastic_basis/2'


def test_demo_vehicle_fins_make_it_statically_stable_and_the_bare_hull_is_not():
    munk, hull, fins_pitch, fins_yaw = pitch_yaw_moments(load_basis(shipped('demo_vehicle.npz')))
    assert munk == pytest.approx(505.6, abs=0.5)
    assert hull == pytest.approx(310.6, abs=0.5)
    assert fins_pitch == pytest.approx(fins_yaw, rel=1e-12) == pytest.approx(723.1, abs=0.5)
    assert hull < munk                                  # finless: unstable
    assert fins_pitch / munk > 1.4                      # the fins alone beat Munk
    assert (fins_pitch + hull) / munk > 2.0             # margin with the hull lift


@pytest.fixture(scope='module')
def remus(tmp_path_factory):
    out = tmp_path_factory.mktemp('remus') / 'remus100.npz'
    assert modes_main([str(CONFIG / 'remus100.yaml'), '-o', str(out), '-q']) == 0
    return load_basis(out)


def test_remus_converted_coefficients_reproduce_prestero(remus):
    h = remus.hydrodynamics
    assert remus.length_m == pytest.approx(1.3327, abs=1e-9)
    assert x_uu(h) == pytest.approx(XUU_PRESTERO, rel=1e-3)
    # hull strips carry Y_vv less Prestero's fin cross-flow term rho S_fin C_df
    assert y_vv(h) == pytest.approx(YVV_PRESTERO + 1030.0 * 0.00665 * 0.56, rel=2e-3)
    assert remus.centre_of_gravity_m[2] - remus.centre_of_buoyancy_m[2] == \
        pytest.approx(-0.0196, abs=5e-5)
    assert remus.mass_kg == pytest.approx(remus.displaced_mass_kg, rel=1e-7)
    assert abs(remus.centre_of_gravity_m[0] - remus.centre_of_buoyancy_m[0]) < 1e-6
    assert [f.x_m + remus.x_origin_in_body_file_m for f in h.fins] == \
        pytest.approx([0.0888] * 4, abs=1e-12)
    assert h.provenance['axial_cd'] == 'given' and h.provenance['strip_cdc'] == 'given'


def test_remus_geometry_defaults_against_prestero():
    """The defaults from the geometry alone land within 1.5x of Prestero's X_uu and Y_vv."""
    text = (CONFIG / 'remus100.yaml').read_text()
    head = text.split('\nhydrodynamics:')[0]
    body = parse_body(head + '\nhydrodynamics: {reference_speed_m_s: 1.5, '
                      'kinematic_viscosity_m2_s: 1.19e-6}\n')
    h = resolve_hydrodynamics(body, beam_nodes(body), 0.0)
    rx, ry = x_uu(h) / XUU_PRESTERO, y_vv(h) / YVV_PRESTERO
    print(f'defaults: X_uu {x_uu(h):.3f} kg/m ({rx:.2f} x Prestero), Y_vv {y_vv(h):.1f} '
          f'kg/m ({ry:.2f} x Prestero)')
    assert rx == pytest.approx(1.063, abs=0.005)
    assert ry == pytest.approx(0.679, abs=0.005)
    assert 1 / 1.5 < rx < 1.5 and 1 / 1.5 < ry < 1.5

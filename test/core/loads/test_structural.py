"""Station loads and sensor sections (core/loads/structural.py) against closed forms and FE solves."""  # noqa: E501
from __future__ import annotations

import dataclasses

from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.stepper import quaternion_from_rpy, Stepper
from hydroelastic_ros.core.loads.structural import (check_stations, cut_operator, Station,
                                                    StructuralModel, tributary_weights)
from hydroelastic_ros.core.modal.beam import assemble, interpolate, point_load_matrix
from hydroelastic_ros.core.modal.dofs import rigid_shapes
from hydroelastic_ros.core.modal.wet_modes import solve_modes
from hydroelastic_ros.io.files.basis import basis_from_result, load_basis
from hydroelastic_ros.io.files.body import parse_body
from hydroelastic_ros.io.files.build import beam_model, fluid_problem
from hydroelastic_ros.io.files.paths import CASE_A, shipped
import numpy as np
import pytest

UNIFORM_BEAM = """
name: uniform_beam
fluid: {{density_kg_m3: {rho}}}
geometry:
  segments:
    - {{type: flat_end, radius_m: 0.1}}
    - {{type: cylinder, length_m: 2.0, radius_m: 0.1}}
    - {{type: flat_end, radius_m: 0.1}}
structure:
  model: euler
  youngs_modulus_pa: 7.0e10
  poisson_ratio: 0.3
  wall_thickness_m: 0.005
  mass_per_length_kg_m: {mass}
mesh: {{elements: 40, panels: 96}}
"""


def _basis(rho, mass=400.0):
    body = parse_body(UNIFORM_BEAM.format(rho=rho, mass=mass))
    res = solve_modes(beam_model(body), fluid_problem(body), n_panels=body.panels)
    return basis_from_result(res, body=body)


@pytest.fixture(scope='module')
def vacuum():
    return _basis(0.1)           # the lowest density a body accepts: added mass ~1e-6 of m


@pytest.fixture(scope='module')
def water():
    return _basis(1025.0, 30.0)    # added mass ≈ the structural mass


def _static_state(st, wrench):
    """State at rest with the modes in static equilibrium under ``wrench`` (η̈ = 0)."""
    s = st.initial_state()
    eta = st.generalized_force(s.q, wrench) / st.omega ** 2
    return dataclasses.replace(s, eta=eta)


def _evaluate(model, st, s, wrench):
    return model.evaluate(s.q[None], s.nu[None], s.eta[None], s.eta_dot[None], wrench[None],
                          gravity_mps2=st.config.gravity_mps2)


def test_tributary_weights_and_cut_resultant():
    x = np.linspace(-1.0, 1.0, 5)                              # elements of 0.5
    assert tributary_weights(x, -2.0).tolist() == [1.0] * 5
    assert tributary_weights(x, 0.0).tolist() == [0.0, 0.0, 0.5, 1.0, 1.0]
    assert tributary_weights(x, 0.125).tolist() == [0.0, 0.0, 0.25, 1.0, 1.0]
    # a unit heave force on the nose node, cut at the origin: force 1 and moment −1 about y
    f = np.zeros(30)
    f[6 * 4 + 2] = 1.0
    assert cut_operator(x, 0.0) @ f == pytest.approx([0, 0, 1, 0, -1, 0])


def test_uniform_free_free_beam_under_an_end_force_matches_the_closed_form(vacuum):
    """
    Shear F(1−ξ)(1−3ξ) and moment F L ξ(1−ξ)² at ξ = x/L from the loaded end, within 0.5 %.

    A steady transverse force at the tail of a uniform free–free Euler beam, in near-vacuum
    fluid, gravity off, with the default modal truncation (modes up to 120 Hz: one bending
    mode per plane), in the static state of the retained modes and after a damped run.
    """
    b = vacuum
    L = b.length_m
    ratio = b.added_mass_matrix.trace() / b.mass_matrix.trace()
    assert ratio < 1e-5
    st = Stepper(b, validate({'gravity_mps2': 0.0, 'modal_damping_ratio': 0.7}))
    assert 0 < st.n_modes < b.n_modes                   # truncated
    xi = np.array([1 / 3, 0.5, 0.25, 0.75, 0.1])
    stations = [Station(f's{i}', b.x_tail_m + v * L) for i, v in enumerate(xi)]
    model = StructuralModel(st, stations)
    F = 1000.0
    for axis, (fi, mi, sgn) in {'z': (2, 4, 1.0), 'y': (1, 5, -1.0)}.items():
        w = np.zeros(6)
        w[fi] = F
        shear = F * (1 - xi) * (1 - 3 * xi)
        moment = F * L * xi * (1 - xi) ** 2
        s_static = _static_state(st, w)
        s_run = st.advance(st.initial_state(), w, 2000)            # 2 s at ζ = 0.7
        for s in (s_static, s_run):
            R = _evaluate(model, st, s, w)['loads'][0]
            # the aft part (loaded) pushes the forward part along +F; a force +z at the tail
            # sags the middle: moment about y of the forward part's reaction is −M·(+z)…
            assert R[:, fi] == pytest.approx(shear, rel=5e-3, abs=5e-3 * F)
            assert sgn * R[:, mi] == pytest.approx(moment, rel=5e-3)
            others = np.delete(R, [fi, mi], axis=1)
            assert np.abs(others).max() <= 1e-9 * F * L
    # the figures of the issue: F L/8 at midship and 4 F L/27 at ξ = 1/3
    w = np.array([0.0, 0.0, F, 0.0, 0.0, 0.0])
    R = _evaluate(model, st, _static_state(st, w), w)['loads'][0]
    assert R[1, 4] == pytest.approx(F * L / 8, rel=5e-3)
    assert R[0, 4] == pytest.approx(4 * F * L / 27, rel=5e-3)


def test_axial_and_torsion_loads_of_a_free_beam(vacuum):
    """An end force along x gives N = F(1 − ξ); an end torque gives T = Mx(1 − ξ)."""
    b = vacuum
    st = Stepper(b, validate({'gravity_mps2': 0.0}))
    xi = np.array([0.2, 0.5, 0.8])
    model = StructuralModel(st, [Station(f's{i}', b.x_tail_m + v * b.length_m)
                                 for i, v in enumerate(xi)])
    w = np.array([500.0, 0.0, 0.0, 80.0, 0.0, 0.0])
    R = _evaluate(model, st, _static_state(st, w), w)['loads'][0]
    # the rotary inertia of the thin wall has the same distribution as its mass
    assert R[:, 0] == pytest.approx(500.0 * (1 - xi), rel=5e-3)
    assert R[:, 3] == pytest.approx(80.0 * (1 - xi), rel=5e-3)


def _direct_static(b, st, w):
    """Inertia-relief static solve of the FE + added-mass model: u and the net loads K u."""
    x = b.nodes_x
    K, _ = assemble(x, b.props, b.beam_model)
    B = b.mass_matrix + b.added_mass_matrix
    T = rigid_shapes(x, 0.0)
    f = point_load_matrix(x, st.thrust_x, b.beam_model, b.props) @ w
    a = np.linalg.solve(T.T @ B @ T, T.T @ f)
    BT = B @ T
    n = K.shape[0]
    aug = np.block([[K, BT], [BT.T, np.zeros((6, 6))]])
    u = np.linalg.solve(aug, np.concatenate([f - BT @ a, np.zeros(6)]))[:n]
    return u, K @ u


@pytest.mark.parametrize('max_modes', [1, 0])
def test_submerged_cylinder_matches_a_direct_static_solve(water, max_modes):
    """
    With added mass, at any truncation: the loads equal −S K u of the direct static solve.

    u solves K u = f − B T a, Tᵀ B u = 0 with B = M + A (no modes); the internal load at a
    cut is the resultant forward of it of the elastic forces K u. Also checks that the fluid
    matters here (the vacuum closed form is off by more than 2 %).
    """
    b = water
    assert b.rigid_added_mass[2, 2] > 0.5 * b.mass_kg
    st = Stepper(b, validate({'gravity_mps2': 0.0, 'max_modes': max_modes,
                              'max_mode_frequency_hz': 0.0}))
    xs = b.x_tail_m + b.length_m * np.array([0.3, 0.5, 0.62])
    model = StructuralModel(st, [Station(f's{i}', v) for i, v in enumerate(xs)])
    w = np.array([0.0, 300.0, 2000.0, 0.0, 0.0, 0.0])
    R = _evaluate(model, st, _static_state(st, w), w)['loads'][0]
    _, Ku = _direct_static(b, st, w)
    for i, xc in enumerate(xs):
        direct = -(cut_operator(b.nodes_x, xc) @ Ku)
        assert R[i] == pytest.approx(direct, rel=1e-6, abs=1e-9 * np.abs(direct).max())
    xi = (xs - b.x_tail_m) / b.length_m
    vac = 2000.0 * b.length_m * xi * (1 - xi) ** 2
    assert np.abs(R[:, 4] / vac - 1).max() > 0.02             # 3.2 % (end relief)


def test_sensor_rotation_equals_the_slope_of_the_static_deflection(vacuum):
    """
    The rotations ry = −dw/dx, rz = dv/dx of the direct static solve, within 0.5 %; u, v, w exact.

    One mode retained, so the static correction carries most of the answer.
    """
    b = vacuum
    st = Stepper(b, validate({'gravity_mps2': 0.0, 'max_modes': 1,
                              'max_mode_frequency_hz': 0.0}))
    xs = b.x_tail_m + b.length_m * np.array([0.15, 0.4, 0.9, 1.0])
    sensors = check_stations('sensor_station', [f'imu{i}' for i in range(4)], xs, b.nodes_x)
    model = StructuralModel(st, (), sensors)
    w = np.array([0.0, 700.0, 1500.0, 0.0, 0.0, 0.0])
    s = _static_state(st, w)
    d = _evaluate(model, st, s, w)['sensor'][0]
    u, _ = _direct_static(b, st, w)
    f = interpolate(b.nodes_x, xs, b.beam_model, b.props)
    slope_w, slope_v = f['dw'] @ u, f['dv'] @ u
    assert np.abs(slope_w).min() > 1e-6
    assert d[:, 4] == pytest.approx(-slope_w, rel=5e-3)
    assert d[:, 5] == pytest.approx(slope_v, rel=5e-3)
    assert d[:, 2] == pytest.approx(f['w'] @ u, rel=1e-6)
    # the nose sensor is the tip deflection, the same formula
    tip = st.outputs(s, w).tip_deflection
    assert d[3, :3] == pytest.approx(tip, rel=1e-9, abs=1e-15)
    pose = model.sensor_poses(d[None])[0]
    assert pose[3, 0] == pytest.approx(xs[3] + d[3, 0])
    assert np.linalg.norm(pose[:, 3:], axis=1) == pytest.approx(1.0, abs=1e-15)
    assert pose[:, 4] == pytest.approx(np.sin(d[:, 4] / 2), rel=1e-3)


def test_the_whole_body_is_in_equilibrium_with_every_load_of_the_default_vehicle():
    """
    Vehicle loads, gravity and a command, any state: nothing at the tail, nothing at the nose.

    The cuts just inside the ends carry the loads of one tributary half element, which
    vanish as the element shrinks; here a station on the end nodes sees zero up to
    round-off. And the vectorised hydrodynamic forces equal the scalar ones of the stepper.
    """
    b = load_basis(shipped(CASE_A))
    assert b.hydrodynamics is not None
    st = Stepper(b, validate({'current_velocity': [0.2, -0.1, 0.05]}))
    model = StructuralModel(st, [Station('tail', b.x_tail_m), Station('nose', b.x_nose_m),
                                 Station('mid', 0.0)])
    rng = np.random.default_rng(3)
    m = 5
    q = np.array([quaternion_from_rpy(*rng.normal(0, 0.3, 3)) for _ in range(m)])
    nu = rng.normal(0, 1.0, (m, 6))
    eta = rng.normal(0, 1e-4, (m, st.n_modes))
    eta_dot = rng.normal(0, 1e-2, (m, st.n_modes))
    W = rng.normal(0, 200, (m, 6))
    vc = st.config.current_velocity
    fh = model.hydro_forces(q, nu, eta_dot, vc)
    for i in range(m):
        e = st.loads.elastic_velocity(eta_dot[i])
        f1 = st.loads.point_forces(q[i], nu[i], e, vc)[0]
        assert np.array_equal(fh[i], f1)
    one_f = model.hydro_forces(q[2:3], nu[2:3], eta_dot[2:3], vc)
    assert np.array_equal(one_f[0], fh[2])
    out = model.evaluate(q, nu, eta, eta_dot, W, gravity_mps2=st.config.gravity_mps2,
                         current=vc)
    R = out['loads']
    scale = np.abs(R[:, 2]).max()
    assert scale > 10.0
    assert np.abs(R[:, 0]).max() <= 1e-9 * scale            # tail: the whole body
    assert np.abs(R[:, 1]).max() <= 1e-9 * scale            # nose: nothing
    # one row at a time gives the same bits as all rows
    one = model.evaluate(q[2:3], nu[2:3], eta[2:3], eta_dot[2:3], W[2:3],
                         gravity_mps2=st.config.gravity_mps2, current=vc)
    assert np.array_equal(one['loads'][0], R[2])


@pytest.mark.parametrize('names, xs, message', [
    (['a', 'b'], [0.0], 'has 2 entries'),
    (['a', 'a'], [0.0, 0.1], 'duplicate'),
    (['a'], [float('nan')], 'finite'),
    (['a'], [99.0], 'outside the body'),
    (['9a'], [0.0], 'topic name'),
    (['a b'], [0.0], 'topic name'),
])
def test_bad_stations_are_refused_with_a_reason(names, xs, message):
    with pytest.raises(ValueError, match=message):
        check_stations('load_station', names, xs, np.linspace(-1, 1, 5))


def test_outer_fibre_bending_stress_is_m_r_over_i(vacuum):
    """σ = M r / I with I = π(r⁴ − r_i⁴)/4 of the wall, at midship under an end force."""
    from hydroelastic_ros.io.files.structure import section_stress_data
    b = vacuum
    r, E = section_stress_data(b)
    assert E == 7.0e10 and r == pytest.approx(0.1)
    st = Stepper(b, validate({'gravity_mps2': 0.0}))
    model = StructuralModel(st, [Station('midship', 0.0)], section_radius_m=r,
                            youngs_modulus_pa=E)
    w = np.array([0.0, 600.0, 800.0, 0.0, 0.0, 0.0])
    out = _evaluate(model, st, _static_state(st, w), w)
    M = 1000.0 * b.length_m / 8                                  # |F| L / 8
    inertia = np.pi * (0.1 ** 4 - 0.095 ** 4) / 4
    assert out['stress'][0, 0] == pytest.approx(M * 0.1 / inertia, rel=5e-3)
    bare = StructuralModel(st, [Station('midship', 0.0)])
    assert np.isnan(_evaluate(bare, st, _static_state(st, w), w)['stress']).all()

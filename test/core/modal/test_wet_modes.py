"""
Dry and wet modes.

Eigen residuals, orthogonality, classification, consistency of the added mass from one
factorisation, and closed-form limits.
"""
from __future__ import annotations

from hydroelastic_ros.core.modal.added_mass import FluidProblem, rigid_added_mass
from hydroelastic_ros.core.modal.dofs import rigid_shapes
from hydroelastic_ros.core.modal.wet_modes import eigen_residual, mac_matrix, solve_modes
from hydroelastic_ros.io.files.body import parse_body
from hydroelastic_ros.io.files.build import beam_model, fluid_problem
import numpy as np
import pytest

CAPSULE = """
fluid: {{density_kg_m3: 1000.0}}
geometry:
  segments:
    - {{type: hemispherical_cap, radius_m: {r}}}
    - {{type: cylinder, length_m: {lc}, radius_m: {r}}}
    - {{type: hemispherical_cap, radius_m: {r}}}
structure:
  model: euler
  section: {{EI_Nm2: 2.0e6, EA_N: 1.0e9, GJ_Nm2: 1.5e6}}
  mass_per_length_kg_m: {m}
mesh: {{elements: {ne}, panels: {np_}}}
"""


@pytest.fixture(scope='module')
def capsule():
    body = parse_body(CAPSULE.format(r=0.1, lc=2.8, m=40.0, ne=30, np_=240))
    beam, prob = beam_model(body), fluid_problem(body)
    return body, beam, prob, solve_modes(beam, prob, n_panels=body.panels)


def test_eigen_residuals_and_mass_orthogonality(capsule):
    _, _, _, res = capsule
    B = res.M + res.added.beam
    T = rigid_shapes(res.nodes_x, 0.0)
    for m in res.wet:
        assert eigen_residual(res.K, B, m) < 1e-8
        assert m.shape @ B @ m.shape == pytest.approx(1.0, rel=1e-10)
        assert np.max(np.abs(T.T @ B @ m.shape)) < 1e-9         # mean axis
    for m in res.dry:
        assert eigen_residual(res.K, res.M, m) < 1e-8
    W = np.column_stack([m.shape for m in res.wet])
    G = W.T @ B @ W
    assert np.max(np.abs(G - np.eye(G.shape[0]))) < 1e-9


def test_planes_degenerate_and_classified(capsule):
    _, _, _, res = capsule
    fz = [m.freq_hz for m in res.wet if m.kind == 'bending_z']
    fy = [m.freq_hz for m in res.wet if m.kind == 'bending_y']
    np.testing.assert_allclose(fz, fy, rtol=1e-9)
    for m in res.wet:
        others = [i for i in range(6) if i not in {'bending_z': (2, 4), 'bending_y': (1, 5),
                                                   'axial': (0,), 'torsion': (3,)}[m.kind]]
        assert np.all(m.shape.reshape(-1, 6)[:, others] == 0.0)
    # MAC pairing dry↔wet is a permutation with strong diagonal
    for iw, idry, mac in res.pairs:
        assert res.wet[iw].kind == res.dry[idry].kind and mac > 0.9


def test_torsion_has_no_added_mass(capsule):
    _, _, _, res = capsule
    for iw, idry, _ in res.pairs:
        if res.wet[iw].kind == 'torsion':
            assert res.wet[iw].freq_hz == pytest.approx(res.dry[idry].freq_hz, rel=1e-12)


def test_rigid_matrix_from_same_factorisation_equals_projection(capsule):
    """Item 8: the 6×6 from rigid right-hand sides equals Tᵀ A T of the beam matrix."""
    _, _, _, res = capsule
    T = rigid_shapes(res.nodes_x, 0.0)
    proj = T.T @ res.added.beam @ T
    scale = np.abs(res.added.rigid).max()
    np.testing.assert_allclose(proj, res.added.rigid, atol=2e-4 * scale)


def test_added_mass_matrix_symmetric_psd(capsule):
    _, _, _, res = capsule
    A = res.added.beam
    assert np.array_equal(A, A.T)
    ev = np.linalg.eigvalsh(A)
    assert ev.min() >= -1e-9 * ev.max()


def test_dry_uniform_free_free_beam(capsule):
    body, beam, _, res = capsule
    L = body.meridian.length
    beta = np.array([4.7300408, 7.8532046, 10.9956078])
    f = beta ** 2 / (2 * np.pi * L ** 2) * np.sqrt(2.0e6 / 40.0)
    dry = [m.freq_hz for m in res.dry if m.kind == 'bending_z'][:3]
    np.testing.assert_allclose(dry, f, rtol=1e-3)


def test_slender_wet_ratio_near_strip_theory_and_above_it():
    """
    Check a slender body's first wet/dry ratio against strip theory.

    L/D = 30: the first wet/dry ratio lies within 3 % of the strip value
    [1 + ρπr²/m]^−½ and above it (3-D end relief lowers the added mass).
    """
    r, m = 0.05, 12.0
    body = parse_body(CAPSULE.format(r=r, lc=3.0 - 2 * r, m=m, ne=40, np_=320))
    res = solve_modes(beam_model(body), fluid_problem(body), n_panels=body.panels, n_keep=2)
    strip = (1 + 1000 * np.pi * r * r / m) ** -0.5
    iw, idry, _ = next(p for p in res.pairs if res.wet[p[0]].name == 'bend_z_1')
    ratio = res.wet[iw].freq_hz / res.dry[idry].freq_hz
    assert strip < ratio < strip * 1.03
    xb, ca = res.ca_distribution['bend_z_1']
    mid = np.abs(xb - 0.5 * (xb[0] + xb[-1])) < 0.2 * 3.0
    assert np.nanmean(ca[mid]) == pytest.approx(1.0, abs=0.04)
    assert ca[0] < np.nanmean(ca[mid]) and ca[-1] < np.nanmean(ca[mid])


def test_convergence_reported_and_small(capsule):
    _, _, _, res = capsule
    assert 0 < res.added_mass_convergence < 0.01


def test_fluid_only_rigid_added_mass_of_a_sphere():
    from hydroelastic_ros.core.modal.geometry import Meridian
    prob = FluidProblem(meridian=Meridian.sphere(0.5), rho=1000.0)
    A = rigid_added_mass(prob, n_panels=320, origin_x=0.0)
    m = 1000 * 4 / 3 * np.pi * 0.125
    np.testing.assert_allclose(np.diag(A)[:3], 0.5 * m, rtol=3e-3)


def test_mac_matrix_identity():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(10, 3))
    W = np.eye(10)
    np.testing.assert_allclose(np.diag(mac_matrix(a, a, W)), 1.0)


@pytest.mark.parametrize('ka', [0.25, 0.5])
def test_sectional_ca_of_a_travelling_wave_matches_bessel_closed_form(ka):
    """
    Check the sectional C_a of a travelling wave against the Bessel closed form.

    On a long capsule, a bending wave w = cos kx has the 2-D-in-x sectional coefficient of
    an infinite cylinder, C_a = K1(ka) / (ka |K1'(ka)|) (potential φ ∝ K1(kr) cos θ cos kx);
    the binned C_a(x) of :func:`ca_distribution` at mid-body matches it within 1 %.
    """
    from scipy.special import kv, kvp
    from hydroelastic_ros.core.modal.added_mass import beam_added_mass
    from hydroelastic_ros.core.modal.wet_modes import Mode, ca_distribution
    r, L = 0.1, 6.0
    body = parse_body(CAPSULE.format(r=r, lc=L - 2 * r, m=40.0, ne=60, np_=560))
    beam, prob = beam_model(body), fluid_problem(body)
    x = beam.nodes_x
    k = ka / r
    shape = np.zeros(6 * x.size)
    shape[2::6] = np.cos(k * (x - x.mean()))
    shape[4::6] = k * np.sin(k * (x - x.mean()))          # ry = −w′
    am = beam_added_mass(prob, x, 'euler', beam.props, n_panels=body.panels, origin_x=0.0)
    xb, ca = ca_distribution(prob, am, Mode('bending_z', 1, 1.0, shape), n_bins=60)
    mid = np.abs(xb - x.mean()) < 0.15 * L
    expected = kv(1, ka) / (ka * abs(kvp(1, ka)))
    assert np.nanmean(ca[mid]) == pytest.approx(expected, rel=0.01)


def test_ballast_off_axis_couples_groups_and_keeps_the_mean_axis():
    """A keel ballast: modes (M+A)-orthogonal to all rigid shapes, r_g = m_b z_b / m."""
    text = CAPSULE.format(r=0.1, lc=2.8, m=40.0, ne=30, np_=240).replace(
        '  mass_per_length_kg_m: 40.0\n',
        '  mass_per_length_kg_m: 40.0\n  lumped_masses: [{x_m: 1.2, mass_kg: 6.0, z_m: -0.07}]\n')
    body = parse_body(text)
    beam, prob = beam_model(body), fluid_problem(body)
    res = solve_modes(beam, prob, n_panels=body.panels)
    assert res.centre_of_gravity[2] == pytest.approx(6.0 * -0.07 / res.mass, rel=1e-12)
    B = res.M + res.added.beam
    T = rigid_shapes(res.nodes_x, 0.0)
    psi = np.column_stack([m.shape for m in res.wet])
    scale = np.sqrt(np.diag(T.T @ B @ T))
    assert np.max(np.abs(T.T @ B @ psi) / scale[:, None]) < 1e-9
    assert np.allclose(np.einsum('ij,ij->j', psi, B @ psi), 1.0, rtol=1e-10)
    for m in res.wet[:6]:
        assert eigen_residual(res.K, B, m) < 1e-8
    kinds = {m.kind for m in res.wet}
    assert {'bending_z', 'bending_y', 'axial', 'torsion'} <= kinds
    # the first bending modes barely feel 6 kg on 130 kg
    plain = solve_modes(beam_model(parse_body(CAPSULE.format(r=0.1, lc=2.8, m=40.0, ne=30,
                                                             np_=240))), prob,
                        n_panels=body.panels)
    f0 = {m.name: m.freq_hz for m in plain.wet}
    for m in res.wet:
        if m.name == 'bend_z_1':
            assert m.freq_hz == pytest.approx(f0['bend_z_1'], rel=0.1)

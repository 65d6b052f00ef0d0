"""
Basis family over the wetted fraction: endpoints against single bases, s = 0 against dry.

The endpoint checks run the shipped paper body at its shipped mesh (66 elements, 320
panels): the family at s = 1 (``none``) against the single Case A basis, at s = 0.5 against
Case B, and ``phi_zero`` at both against the single ``phi_zero`` bases. The family differs
from a single basis only by truncating the dry modes kept as coordinates (the BEM is the same
solve), so these checks bound the reduction error: frequencies within 0.5 %, C_a of the
paper's modes within 0.2 % (measured: frequencies ≤ 0.09 %, C_a ≤ 0.05 %).
"""
from __future__ import annotations

from hydroelastic_ros.core.modal.family import solve_family
from hydroelastic_ros.core.modal.wet_modes import solve_modes
from hydroelastic_ros.io.files.body import load_body
from hydroelastic_ros.io.files.build import check_family_solvable, check_solvable
import numpy as np
import pytest

FRACTIONS = (0.0, 0.4, 0.5, 0.6, 1.0)
#: The paper's Table 1 modes and the tolerances of issue 11.
PAPER_MODES = ('bend_z_1', 'bend_z_2', 'bend_z_3', 'axial_1')
FREQ_TOL, CA_TOL = 5e-3, 2e-3


def _paper_body():
    from pathlib import Path
    return load_body(Path(__file__).resolve().parents[3] / 'config' / 'paper_body.yaml')


@pytest.fixture(scope='module', params=['none', 'phi_zero'])
def case(request):
    fs = request.param
    body = _paper_body().with_immersion(free_surface=fs)
    s = np.array(FRACTIONS if fs == 'none' else (0.0, 0.5, 1.0))
    problems, beam = check_family_solvable(body, s)
    fam = solve_family(beam, problems, s, n_panels=body.panels, free_surface=fs, rho=1000.0)
    singles = {}
    for si in (0.5, 1.0):
        prob, b = check_solvable(body.with_immersion(wetted_fraction=si))
        singles[si] = solve_modes(b, prob, n_panels=body.panels)
    return fs, fam, singles


@pytest.mark.parametrize('s', [0.5, 1.0])
def test_endpoints_reproduce_single_bases(case, s):
    fs, fam, singles = case
    single = singles[s]
    i = int(np.nonzero(fam.fractions == s)[0][0])
    ref = {m.name: m for m in single.wet}
    assert set(fam.wet_names) == set(ref)
    for j, name in enumerate(fam.wet_names):
        assert fam.wet_freq_hz[i, j] == pytest.approx(ref[name].freq_hz, rel=FREQ_TOL), name
        if name in PAPER_MODES:
            assert fam.wet_ca[i, j] == pytest.approx(ref[name].ca, rel=CA_TOL), name
    # the rigid 6x6 is the same BEM solve; its rigid block in the coordinates agrees too
    np.testing.assert_allclose(fam.rigid_added_mass[i], single.added.rigid, rtol=1e-12,
                               atol=1e-9)
    np.testing.assert_allclose(fam.added_mass_q[i][:6, :6], single.added.rigid, rtol=1e-6,
                               atol=1e-6 * np.abs(single.added.rigid).max())
    if fs == 'none' and s == 1.0:      # the paper's Case A: about 0.9 of the displaced mass
        disp = 1000.0 * fam.wetted_volume[i]
        assert fam.rigid_added_mass[i][2, 2] / disp == pytest.approx(0.90, abs=0.01)


def test_dry_fraction_equals_dry_modes(case):
    _, fam, singles = case
    assert fam.fractions[0] == 0.0
    assert not np.any(fam.added_mass_q[0]) and not np.any(fam.rigid_added_mass[0])
    dry = {m.name: m.freq_hz for m in singles[1.0].dry}
    for j, name in enumerate(fam.wet_names):
        assert fam.wet_freq_hz[0, j] == pytest.approx(dry[name], rel=1e-9), name
    # no added mass, so C_a = 0 (finite: the ratio to the zero displaced mass has no limit)
    assert fam.wetted_volume[0] == 0.0 and np.all(fam.wet_ca[0] == 0.0)


def test_coordinates_fixed_and_matrices_psd(case):
    _, fam, _ = case
    nq = fam.coordinates.shape[1]
    assert nq == 6 + 4 * 30
    w2 = (2 * np.pi * np.array([m.freq_hz for m in fam.dry])) ** 2
    kq = fam.stiffness_q
    assert np.allclose(np.diag(kq)[6:], w2, rtol=1e-8)
    off = kq - np.diag(np.diag(kq))
    assert np.abs(off).max() <= 1e-8 * w2.max()
    assert np.abs(np.diag(kq)[:6]).max() <= 1e-6 * w2.max()
    assert np.allclose(fam.mass_q[6:, 6:], np.eye(nq - 6), atol=1e-9)
    assert np.abs(fam.mass_q[:6, 6:]).max() <= 1e-9 * fam.mass
    for a in fam.added_mass_q:
        assert np.array_equal(a, a.T)
        assert np.linalg.eigvalsh(a).min() >= -1e-9 * max(np.abs(a).max(), 1.0)


def test_wet_frequencies_at_or_below_dry(case):
    """M + A(s) >= M (A positive semidefinite), so by Courant–Fischer ω_k(s) <= ω_k(0)."""
    _, fam, _ = case
    assert np.all(fam.wet_freq_hz <= fam.wet_freq_hz[0] * (1 + 1e-9))


def test_heave_added_mass_grows_with_the_wetted_length(case):
    """
    Heave added mass rises with s, at the strip-theory rate ρπR²L on the mid-body cylinder.

    Each extra length of wetted cylinder adds its 2-D added mass ρπR² per metre (C_a = 1 for
    a circle); end effects of the two ends move with the waterline, so the slope between
    s = 0.4 and 0.6 matches ρπR²L = 648 kg per unit s within 5 % (measured −2.8 %).
    """
    fs, fam, _ = case
    a = fam.rigid_added_mass[:, 2, 2]
    assert np.all(np.diff(a) > 0)
    if fs == 'none':
        s = fam.fractions
        sel = (s >= 0.4) & (s <= 0.6)
        slope = np.diff(a[sel]) / np.diff(s[sel])
        strip = 1000.0 * np.pi * 0.25 ** 2 * 3.3
        assert np.all(np.abs(slope / strip - 1) < 0.05), slope / strip
        # smooth: the slope varies by less than 2 % between neighbouring intervals
        assert np.all(np.abs(np.diff(slope)) < 0.02 * strip)

"""
Axisymmetric ring-source BEM against closed forms.

Tolerances (measured values at DEFAULT_PANELS = 320 in brackets):
sphere 0.3 % [<= 0.05 %], Lamb spheroids 0.5 % [<= 0.04 %], capsule L/D = 20 mid-body strip
C_a 2 % [~0.1 %], image sphere 0.3 % [<= 0.06 %], hemisphere at a plane 0.1 % [0.03 %].
"""
from hydroelastic_ros.core.modal import bem as B
from hydroelastic_ros.core.modal.bem import (AxisymmetricBEM, DEFAULT_PANELS, richardson,
                                             rigid_added_mass, rigid_normal_velocity, ring_kernels)
from hydroelastic_ros.core.modal.dofs import RIGID_DOFS
from hydroelastic_ros.core.modal.geometry import Meridian
import numpy as np
import pytest
from scipy.integrate import quad

RHO = 1000.0
SU, SW, HV, RL, PT, YW = (RIGID_DOFS.index(k) for k in
                          ('surge', 'sway', 'heave', 'roll', 'pitch', 'yaw'))
PAPER = [[0, 0], [0, .25], [3.1, .25], [3.3, 0]]


def lamb(a, b):
    e = np.sqrt(1 - (b / a) ** 2)
    L = np.log((1 + e) / (1 - e))
    a0 = 2 * (1 - e * e) / e ** 3 * (0.5 * L - e)
    b0 = 1 / e ** 2 - (1 - e * e) / (2 * e ** 3) * L
    kp = e ** 4 * (b0 - a0) / ((2 - e * e) * (2 * e * e - (2 - e * e) * (b0 - a0)))
    return a0 / (2 - a0), b0 / (2 - b0), kp


# ------------------------------------------------------------------------------ kernels
def _ref_kernels(x, r, nx, nr, xs, rs):
    def q(f):
        return quad(f, 0, 2 * np.pi, epsabs=1e-12, epsrel=1e-10, limit=200, points=[np.pi])[0]

    def R(p):
        return np.sqrt((x - xs) ** 2 + r * r + rs * rs - 2 * r * rs * np.cos(p))

    out = []
    for m in (0, 1):
        g = rs * q(lambda p: np.cos(m * p) / R(p))
        # d/dn of 1/R at the field point: -(n . (P - Q)) / R^3 in the meridian plane psi
        h = rs * q(lambda p: -np.cos(m * p) * (nx * (x - xs) + nr * (r - rs * np.cos(p)))
                   / R(p) ** 3)
        out.append((g, h))
    return out[0][0], out[1][0], out[0][1], out[1][1]


@pytest.mark.parametrize('case', [
    (0.3, 1.0, 0.6, 0.8, 0.0, 0.9),        # generic
    (0.0, 1.0, 0.0, 1.0, 0.01, 1.001),     # near-singular (k^2 ~ 1)
    (0.0, 1e-4, -1.0, 0.0, 0.2, 0.3),      # field next to the axis (k^2 ~ 1e-3)
    (0.0, 0.3, 0.0, 1.0, 0.05, 1e-7),      # source ring next to the axis
    (0.0, 0.5, 0.6, 0.8, 1.0, 0.25),       # k^2 ~ 0.37 (elliptic branch)
    (0.0, 0.05, 0.6, 0.8, 0.6, 0.05),      # k^2 just below the switch
])
def test_ring_kernels_against_quadrature(case):
    x, r, nx, nr, xs, rs = case
    got = ring_kernels(x, r, nx, nr, xs, rs)
    ref = _ref_kernels(x, r, nx, nr, xs, rs)
    for g, e in zip(got, ref):
        assert np.isfinite(g)
        assert g == pytest.approx(e, rel=1e-8, abs=1e-12 * max(1.0, abs(ref[0])))


def test_no_nan_near_axis_640():
    for body in (Meridian.sphere(1.0), Meridian.from_points(PAPER), Meridian.spheroid(10, 1)):
        bem = AxisymmetricBEM(body.panelize(640))
        for m in (0, 1):
            S, D = bem.influence(m)
            assert np.all(np.isfinite(S)) and np.all(np.isfinite(D))
        A = rigid_added_mass(body.panelize(640), RHO)
        assert np.all(np.isfinite(A))


# ------------------------------------------------------------------------------ sphere
def test_sphere_all_directions():
    a = 0.7
    m = Meridian.sphere(a, xc=0.3)
    V = m.volume()
    A = rigid_added_mass(m, RHO, origin_x=0.3)
    for k in (SU, SW, HV):
        assert A[k, k] / (RHO * V) == pytest.approx(0.5, rel=3e-3)
    # pitch / yaw / roll of a sphere about its centre carry no fluid
    scale = RHO * V * a * a
    assert abs(A[PT, PT]) < 1e-10 * scale and abs(A[YW, YW]) < 1e-10 * scale
    assert np.all(A[RL] == 0) and np.all(A[:, RL] == 0)
    np.testing.assert_allclose(A, A.T, atol=0)
    off = A - np.diag(np.diag(A))
    assert np.abs(off).max() < 1e-9 * RHO * V * a


@pytest.mark.parametrize('ratio', [2.0, 5.0, 10.0])
def test_lamb_spheroid(ratio):
    b = 0.3
    a = ratio * b
    m = Meridian.spheroid(a, b)
    V = m.volume()
    k1, k2, kp = lamb(a, b)
    A = rigid_added_mass(m, RHO)
    assert A[SU, SU] / (RHO * V) == pytest.approx(k1, rel=5e-3)
    assert A[SW, SW] / (RHO * V) == pytest.approx(k2, rel=5e-3)
    assert A[HV, HV] == A[SW, SW]
    inertia = RHO * V * (a * a + b * b) / 5
    assert A[PT, PT] / inertia == pytest.approx(kp, rel=5e-3)
    assert A[YW, YW] == A[PT, PT]


def test_capsule_strip_limit():
    """L/D = 20: the sectional sway added mass at mid-body is rho pi r^2 within 2 %."""
    R = 0.5
    m = Meridian.capsule(R, 19.0)                 # total length 20, D = 1
    bem = AxisymmetricBEM(m.panelize(DEFAULT_PANELS))
    p = bem.panels
    _, b1 = rigid_normal_velocity(p)
    phi = bem.potentials(1, b1[:, :1])
    dens = bem.panel_added_mass_density(1, phi[:, 0], b1[:, 0], RHO)
    sel = np.abs(p.xc) < 1.0
    ca = dens[sel].sum() / (p.x2[sel] - p.x1[sel]).sum() / (RHO * np.pi * R * R)
    assert ca == pytest.approx(1.0, rel=2e-2)
    assert ca < 1.0                                # 3-D relief
    # densities sum to the added-mass entry
    A = bem.added_mass(1, b1[:, :1], RHO).matrix[0, 0]
    assert dens.sum() == pytest.approx(A, rel=1e-12)


# ------------------------------------------------------------------------------ convergence
def test_convergence_rate_and_richardson():
    m = Meridian.sphere(1.0)
    V = m.volume()
    ns = np.array([80, 160, 320])
    vals = np.array([rigid_added_mass(m, RHO, n_panels=int(n))[[SU, SW], [SU, SW]]
                     for n in ns]) / (RHO * V)
    err = np.abs(vals - 0.5)
    for k in range(2):
        slope = np.polyfit(np.log(ns), np.log(err[:, k]), 1)[0]
        assert -1.2 < slope < -0.75, slope     # O(1/N); measured -0.84 (-0.93 on 160-640)
        rich = richardson(vals[-1, k], vals[-2, k])
        # Richardson on 320/160 improves the error at 320 at least 5-fold (measured 7.5x)
        assert abs(rich - 0.5) < err[-1, k] / 5
    # spheroid a/b = 5, sway and yaw
    sp = Meridian.spheroid(1.5, 0.3)
    k1, k2, kp = lamb(1.5, 0.3)
    Vs = sp.volume()
    a160 = rigid_added_mass(sp, RHO, n_panels=160)
    a320 = rigid_added_mass(sp, RHO, n_panels=320)
    r = richardson(a320, a160)
    assert abs(r[SU, SU] / (RHO * Vs) / k1 - 1) < 1e-4
    assert abs(r[SW, SW] / (RHO * Vs) / k2 - 1) < 1e-4


def test_richardson_helper():
    assert richardson(1.5, 2.0) == pytest.approx(1.0)
    assert richardson(1.25, 2.0, order=2) == pytest.approx(1.0)
    with pytest.raises(ValueError, match='order'):
        richardson(1.0, 1.0, order=0)


# ------------------------------------------------------------------------------ symmetry
def test_beam_shapes_symmetric_psd():
    """20 random smooth beam shapes on an a/b = 5 spheroid: symmetric, PSD."""
    rng = np.random.default_rng(1)
    a, b = 2.5, 0.5
    bem = AxisymmetricBEM(Meridian.spheroid(a, b).panelize(DEFAULT_PANELS))
    p = bem.panels
    xi = p.xc / a
    V = np.polynomial.legendre.legvander(xi, 7)              # P_0..P_7
    dV = np.column_stack([np.polynomial.legendre.legval(xi, np.eye(8)[k], tensor=False)
                          for k in range(8)])
    dV = np.column_stack([np.polynomial.legendre.legval(
        xi, np.polynomial.legendre.legder(np.eye(8)[k])) / a for k in range(8)])
    C = rng.standard_normal((8, 20))
    w, dw = V @ C, dV @ C
    b1 = w * p.nr[:, None] - p.rc[:, None] * dw * p.nx[:, None]
    res = bem.added_mass(1, b1, RHO)
    assert res.asymmetry < 5e-3                                 # measured ~1e-4
    ev = np.linalg.eigvalsh(res.matrix)
    assert ev.min() >= -1e-9 * ev.max()
    # axial shapes (m = 0)
    u = V @ C
    res0 = bem.added_mass(0, u * p.nx[:, None], RHO)
    assert res0.asymmetry < 5e-3
    ev0 = np.linalg.eigvalsh(res0.matrix)
    assert ev0.min() >= -1e-9 * ev0.max()
    # a rigid column reproduces the rigid added mass
    A = rigid_added_mass(p, RHO)
    bt = np.column_stack([p.nr, b1[:, 0]])
    assert bem.added_mass(1, bt, RHO).matrix[0, 0] == pytest.approx(A[SW, SW], rel=1e-12)


def test_coupling_signs():
    """
    Heave-pitch and sway-yaw couplings have opposite signs (dofs.py conventions).

    About the tail (origin_x = 0) all the body lies at x > 0, so a yaw rate moves every
    section in +y: A[sway, yaw] > 0; a pitch rate moves every section in -z:
    A[heave, pitch] < 0.
    """
    m = Meridian.from_points(PAPER)
    A = rigid_added_mass(m, RHO, origin_x=0.0)
    assert A[SW, YW] > 0 and A[HV, PT] < 0
    assert A[HV, PT] == -A[SW, YW]
    # strip estimate of the coupling: int rho pi r^2 x dx ~ rho V x_B (within 15 %)
    assert A[SW, YW] == pytest.approx(A[SW, SW] * m.centroid_x(), rel=0.15)
    # transfer of the origin: A_yaw,sway(x0) = A_yaw,sway(0) - x0 A_sway,sway
    x0 = m.centroid_x()
    A2 = rigid_added_mass(m, RHO, origin_x=x0)
    assert A2[SW, YW] == pytest.approx(A[SW, YW] - x0 * A[SW, SW], rel=1e-10)
    assert A2[YW, YW] == pytest.approx(A[YW, YW] - 2 * x0 * A[SW, YW] + x0 ** 2 * A[SW, SW],
                                       rel=1e-10)
    np.testing.assert_allclose(A, A.T, rtol=0, atol=0)
    assert np.linalg.eigvalsh(A).min() >= -1e-9 * np.abs(A).max()


# ------------------------------------------------------------------------------ image
@pytest.mark.parametrize('h', [3.0, 4.0, 6.0])
def test_image_sphere_phi_zero(h):
    """
    Sphere of radius a, centre at depth h below the plane x = 0, phi = 0 on the plane.

    The asymptote 1/2 (1 - c (a/h)^3) is truncated at O((a/h)^3); the next image term is
    O((a/h)^6).  Direct BEM values must match within 0.3 % (discretisation dominates); the
    ratio to the free-space BEM value (discretisation cancels) must match within
    0.1 (a/h)^6 (measured 0.05, 0.045, 0.017 (a/h)^6 for h/a = 3, 4, 6).
    """
    a = 1.0
    m = Meridian.sphere(a, xc=-h)
    V = m.volume()
    A = rigid_added_mass(m, RHO, origin_x=-h, image_plane_x=0.0)
    A0 = rigid_added_mass(m, RHO, origin_x=-h)
    for k, c in ((SU, 3 / 8), (SW, 3 / 16)):
        asym = 0.5 * (1 - c * (a / h) ** 3)
        assert A[k, k] / (RHO * V) == pytest.approx(asym, rel=3e-3)
        ratio = 0.5 * A[k, k] / A0[k, k]
        assert abs(ratio / asym - 1) < 0.1 * (a / h) ** 6
    # a rigid wall (+ image) raises the added mass instead
    Aw = rigid_added_mass(m, RHO, origin_x=-h, image_plane_x=0.0, image_sign=1.0)
    assert Aw[SU, SU] / A0[SU, SU] == pytest.approx(1 + 3 / 8 * (a / h) ** 3,
                                                    abs=0.1 * (a / h) ** 6 + 1e-4)


def test_image_sphere_close_is_off_asymptote():
    """At h/a = 1.5 the O((a/h)^3) asymptote is off by > 0.3 %: the test above can fail."""
    m = Meridian.sphere(1.0, xc=-1.5)
    A = rigid_added_mass(m, RHO, origin_x=-1.5, image_plane_x=0.0)
    A0 = rigid_added_mass(m, RHO, origin_x=-1.5)
    ratio = 0.5 * A[SU, SU] / A0[SU, SU]
    assert abs(ratio / (0.5 * (1 - 3 / 8 / 1.5 ** 3)) - 1) > 3e-3


def test_hemisphere_at_plane():
    """
    Check a hemisphere at a plane against half the sphere's added mass.

    Clipped sphere (x <= 0) with an image at x = 0: sway with a wall (+) and surge with
    phi = 0 (-) are half of the whole sphere's, i.e. C = 1/2 on the hemisphere volume.
    """
    hemi = Meridian.sphere(1.0).clip(0.0)
    V = hemi.volume()
    Aw = rigid_added_mass(hemi, RHO, image_plane_x=0.0, image_sign=1.0)
    Az = rigid_added_mass(hemi, RHO, image_plane_x=0.0, image_sign=-1.0)
    assert Aw[SW, SW] / (RHO * V) == pytest.approx(0.5, rel=1e-3)
    assert Az[SU, SU] / (RHO * V) == pytest.approx(0.5, rel=1e-3)


# ------------------------------------------------------------------------------ errors
def test_errors():
    p = Meridian.sphere(1.0).panelize(40)
    bem = AxisymmetricBEM(p)
    with pytest.raises(ValueError, match='m = 2'):
        bem.potentials(2, np.ones((40, 1)))
    with pytest.raises(ValueError, match='normal_velocity shape'):
        bem.potentials(0, np.ones((39, 1)))
    with pytest.raises(ValueError, match='finite'):
        bem.potentials(0, np.full((40, 1), np.nan))
    with pytest.raises(ValueError, match='rho'):
        bem.added_mass(0, np.ones((40, 1)), -1.0)
    with pytest.raises(ValueError, match='image_plane_x'):
        AxisymmetricBEM(p, image_plane_x=0.5)
    with pytest.raises(ValueError, match='image_sign'):
        AxisymmetricBEM(p, image_plane_x=2.0, image_sign=0.5)
    with pytest.raises(ValueError, match='meridian_or_panels'):
        rigid_added_mass('sphere', RHO)


def test_lu_cached():
    bem = AxisymmetricBEM(Meridian.sphere(1.0).panelize(40))
    bem.potentials(1, np.ones((40, 1)))
    lu = bem._lu[1]
    bem.potentials(1, np.ones((40, 3)))
    assert bem._lu[1] is lu
    assert B.DEFAULT_PANELS == DEFAULT_PANELS

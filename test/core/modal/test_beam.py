"""
Beam finite elements against closed forms, invariants and convergence rates.

Tolerances are stated at each assertion; every check compares with an independent closed form
or invariant, never with numbers the code printed earlier.
"""
from __future__ import annotations

from hydroelastic_ros.core.modal import beam
from hydroelastic_ros.core.modal.beam import BeamProperties, LumpedMass
from hydroelastic_ros.core.modal.dofs import RIGID_DOFS, rigid_shapes
import numpy as np
import pytest
import scipy.linalg as sla

# free-free Euler beam roots of cos(bL) cosh(bL) = 1
BETA_FREE = np.array([4.730040744862704, 7.853204624095838, 10.995607838001671])

XY = (1, 5)      # (v, rz)
XZ = (2, 4)      # (w, ry)


def plane_dofs(n_nodes: int, comps) -> np.ndarray:
    return np.sort(np.concatenate([6 * np.arange(n_nodes) + c for c in comps]))


def sub(A, idx):
    return A[np.ix_(idx, idx)]


def circular_section(L: float, slenderness: float, ne: int, *, E=2.1e11, nu=0.3, rho=7850.0,
                     shear_scale=1.0, rot_scale=1.0) -> tuple[BeamProperties, dict]:
    """Solid circular section with L / r_g = slenderness (r_g = R / 2)."""
    R = 2.0 * L / slenderness
    A, I = np.pi * R ** 2, np.pi * R ** 4 / 4.0  # noqa: E741 - the second moment
    G = E / (2.0 * (1.0 + nu))
    kappa = 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)
    c = dict(EA=E * A, EI=E * I, GA=kappa * G * A * shear_scale, GJ=G * 2 * I, m=rho * A,
             rI=rho * I * rot_scale, polar=rho * 2 * I)
    p = BeamProperties.uniform(ne, EA=c['EA'], EIy=c['EI'], EIz=c['EI'], GAy=c['GA'],
                               GAz=c['GA'], GJ=c['GJ'], mass=c['m'], polar=c['polar'],
                               rot_y=c['rI'], rot_z=c['rI'])
    return p, c


def hinged_timoshenko_exact(EI, GA, rho_a, rho_i, L, n_max) -> np.ndarray:
    r"""
    Sorted ω² of the hinged–hinged Timoshenko beam (both spectra).

    With w = W sin(kx), θ = Θ cos(kx), k = nπ/L, the equations
    ρA ẅ = κGA (w'' − θ'), ρI θ̈ = EI θ'' + κGA (w' − θ) give the quadratic in ω²
    ρA ρI ω⁴ − (κGA k² ρI + ρA EI k² + ρA κGA) ω² + κGA EI k⁴ = 0
    (Han, Benaroya & Wei 1999, J. Sound Vib. 225:935, hinged–hinged case), and n = 0 gives the
    pure-shear mode ω² = κGA/ρI (w = 0, θ uniform).
    """
    out = [GA / rho_i]
    for n in range(1, n_max + 1):
        k = n * np.pi / L
        a = rho_a * rho_i
        b = -(GA * k ** 2 * rho_i + rho_a * EI * k ** 2 + rho_a * GA)
        c = GA * EI * k ** 4
        d = np.sqrt(b * b - 4 * a * c)
        out += [2 * c / (-b + d), (-b + d) / (2 * a)]       # low root without cancellation
    return np.sort(out)


def hinged_fe(ne, slenderness, comps=XZ, model='timoshenko', **kw):
    L = 1.0
    p, c = circular_section(L, slenderness, ne, **kw)
    x = np.linspace(0.0, L, ne + 1)
    K, M = beam.assemble(x, p, model)
    idx = plane_dofs(x.size, comps)
    k, m = sub(K, idx), sub(M, idx)
    keep = np.ones(idx.size, bool)
    keep[[0, -2]] = False                 # deflection zero at both ends, rotation free
    lam = sla.eigh(sub(k, np.flatnonzero(keep)), sub(m, np.flatnonzero(keep)),
                   eigvals_only=True)
    return lam, c


def uniform_euler(ne, L=2.0, x0=-0.5, **over):
    vals = dict(EA=3.0e6, EIy=4.0e4, EIz=2.5e4, GJ=1.5e4, mass=12.0, polar=0.4,
                GAy=None, GAz=None, rot_y=0.0, rot_z=0.0)
    vals.update(over)
    return np.linspace(x0, x0 + L, ne + 1), BeamProperties.uniform(ne, **vals)


# ------------------------------------------------------------------------------------------
# element-level checks
# ------------------------------------------------------------------------------------------

def test_timoshenko_element_matches_closed_forms():
    """Quadrature of the IIE equals Przemieniecki/Friedman–Kosmatka closed forms (1e-13)."""
    L, EI, GA, rA, rI = 0.7, 3.0, 50.0, 2.0, 1.3
    P = 12 * EI / (GA * L ** 2)
    k, m_t = beam._plane_matrices(L, EI, GA, rA, 0.0, 'timoshenko')
    _, m_r = beam._plane_matrices(L, EI, GA, 0.0, rI, 'timoshenko')
    kc = EI / ((1 + P) * L ** 3) * np.array([
        [12, 6 * L, -12, 6 * L], [6 * L, (4 + P) * L ** 2, -6 * L, (2 - P) * L ** 2],
        [-12, -6 * L, 12, -6 * L], [6 * L, (2 - P) * L ** 2, -6 * L, (4 + P) * L ** 2]])
    a11, a12 = 70 * P ** 2 + 147 * P + 78, (35 * P ** 2 + 77 * P + 44) * L / 4
    a13, a14 = 35 * P ** 2 + 63 * P + 27, -(35 * P ** 2 + 63 * P + 26) * L / 4
    a22, a24 = (7 * P ** 2 + 14 * P + 8) * L ** 2 / 4, -(7 * P ** 2 + 14 * P + 6) * L ** 2 / 4
    mt = rA * L / (210 * (1 + P) ** 2) * np.array([
        [a11, a12, a13, a14], [a12, a22, -a14, a24], [a13, -a14, a11, -a12],
        [a14, a24, -a12, a22]])
    r12, r22, r24 = (3 - 15 * P) * L, (10 * P ** 2 + 5 * P + 4) * L ** 2, \
        (5 * P ** 2 - 5 * P - 1) * L ** 2
    mr = rI / (30 * (1 + P) ** 2 * L) * np.array([
        [36, r12, -36, r12], [r12, r22, -r12, r24], [-36, -r12, 36, -r12], [r12, r24, -r12, r22]])
    for got, want in ((k, kc), (m_t, mt), (m_r, mr)):
        assert np.abs(got - want).max() <= 1e-13 * np.abs(want).max()


def test_euler_element_is_classical_hermite_and_xz_signs_flip():
    """Euler 12×12: ρAL/420 [156, 22L, ...] in x–y; x–z couplings have the opposite sign."""
    L = 0.8
    _, p = uniform_euler(1, L=L)
    Ke, Me = beam.element_matrices(L, p, 'euler')
    m, EI_z, EI_y = 12.0, 2.5e4, 4.0e4
    herm_m = m * L / 420 * np.array([[156, 22 * L, 54, -13 * L], [22 * L, 4 * L * L, 13 * L,
                                     -3 * L * L], [54, 13 * L, 156, -22 * L],
                                    [-13 * L, -3 * L * L, -22 * L, 4 * L * L]])
    herm_k = np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                       [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]]) / L ** 3
    xy, xz = [1, 5, 7, 11], [2, 4, 8, 10]
    s = np.outer([1, -1, 1, -1], [1, -1, 1, -1])
    np.testing.assert_allclose(sub(Me, xy), herm_m, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(sub(Ke, xy), EI_z * herm_k, rtol=1e-13, atol=1e-6)
    np.testing.assert_allclose(sub(Me, xz), s * herm_m, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(sub(Ke, xz), s * EI_y * herm_k, rtol=1e-13, atol=1e-6)
    assert Ke[2, 4] < 0 < Ke[1, 5]                # w–ry vs v–rz coupling


# ------------------------------------------------------------------------------------------
# frequencies
# ------------------------------------------------------------------------------------------

def test_free_free_euler_bending_both_planes_and_six_zero_modes():
    ne, L = 24, 2.0
    x, p = uniform_euler(ne, L=L)
    K, M = beam.assemble(x, p, 'euler')
    lam_all = sla.eigh(K, M, eigvals_only=True)
    # six rigid modes: |λ| < 1e-8 of the first elastic eigenvalue
    assert np.all(np.abs(lam_all[:6]) < 1e-8 * lam_all[6])
    assert lam_all[6] > 1e3 * np.abs(lam_all[:6]).max()
    for comps, EI in ((XY, 2.5e4), (XZ, 4.0e4)):
        idx = plane_dofs(x.size, comps)
        lam = sla.eigh(sub(K, idx), sub(M, idx), eigvals_only=True)
        assert np.all(np.abs(lam[:2]) < 1e-8 * lam[2])            # translation + rotation
        w = np.sqrt(lam[2:5])
        w_exact = BETA_FREE ** 2 * np.sqrt(EI / (12.0 * L ** 4))
        rel = w / w_exact - 1
        assert np.all(np.abs(rel) < 1e-3), rel                  # 0.1 %
        assert np.all(rel > 0)                                  # consistent mass: upper bound


def test_free_free_bar_axial_and_torsion():
    """
    Check free-free bar frequencies against the continuum and the discrete dispersion.

    ω_n = nπ c/L within 0.05 % for n = 1..3 (100 linear elements), and exactly the
    discrete dispersion ω_h² = (6c²/h²)(1 − cos kh)/(2 + cos kh) to 1e-9.
    """
    ne, L = 100, 2.0
    x, p = uniform_euler(ne, L=L)
    K, M = beam.assemble(x, p, 'euler')
    h = L / ne
    for comp, stiff, inertia in ((0, 3.0e6, 12.0), (3, 1.5e4, 0.4)):
        idx = plane_dofs(x.size, (comp,))
        lam = sla.eigh(sub(K, idx), sub(M, idx), eigvals_only=True)
        assert abs(lam[0]) < 1e-9 * lam[1]
        c = np.sqrt(stiff / inertia)
        n = np.arange(1, 4)
        w = np.sqrt(lam[1:4])
        assert np.all(np.abs(w / (n * np.pi * c / L) - 1) < 5e-4)
        kh = n * np.pi / ne
        w_disc = np.sqrt(6 * c * c / h ** 2 * (1 - np.cos(kh)) / (2 + np.cos(kh)))
        np.testing.assert_allclose(w, w_disc, rtol=1e-9)


@pytest.mark.parametrize('slenderness', [10.0, 20.0])
@pytest.mark.parametrize('comps', [XZ, XY])
def test_hinged_timoshenko_against_closed_form(slenderness, comps):
    """First five ω (both spectra, sorted) of a thick hinged–hinged beam within 0.1 %."""
    lam, c = hinged_fe(100, slenderness, comps)
    exact = hinged_timoshenko_exact(c['EI'], c['GA'], c['m'], c['rI'], 1.0, 10)
    rel = np.sqrt(lam[:5] / exact[:5]) - 1
    assert np.all(np.abs(rel) < 1e-3), rel
    # shear matters here: Euler is at least 1 % stiffer for the first mode
    euler1 = (np.pi ** 2) * np.sqrt(c['EI'] / c['m'])
    assert euler1 > 1.01 * np.sqrt(lam[0])


def test_rayleigh_option_of_euler():
    """
    Check Euler with rotary inertia against the Rayleigh beam.

    Hinged ω² = EI k⁴ / (ρA + ρI k²) (Rayleigh beam, Han et
    al. 1999), first 4 modes within 0.01 % on 40 elements; default Euler ignores ρI.
    """
    ne, L = 40, 1.0
    p, c = circular_section(L, 10.0, ne)
    x = np.linspace(0.0, L, ne + 1)
    for rot, rho_i in ((True, c['rI']), (None, 0.0)):
        K, M = beam.assemble(x, p, 'euler', rotary_inertia=rot)
        idx = plane_dofs(x.size, XZ)
        keep = np.flatnonzero(~np.isin(np.arange(idx.size), [0, idx.size - 2]))
        lam = sla.eigh(sub(sub(K, idx), keep), sub(sub(M, idx), keep), eigvals_only=True)
        k = np.arange(1, 5) * np.pi / L
        exact = c['EI'] * k ** 4 / (c['m'] + rho_i * k ** 2)
        np.testing.assert_allclose(np.sqrt(lam[:4]), np.sqrt(exact), rtol=1e-4)


def test_timoshenko_tends_to_euler():
    """GA → ∞ (×1e9) and ρI → 0: Timoshenko ω within 1e-6 of Euler (first 6, both planes)."""
    ne = 20
    p_t, c = circular_section(1.0, 15.0, ne, shear_scale=1e9, rot_scale=0.0)
    x = np.linspace(0.0, 1.0, ne + 1)
    K_t, M_t = beam.assemble(x, p_t, 'timoshenko')
    K_e, M_e = beam.assemble(x, p_t, 'euler')
    lam_t = sla.eigh(K_t, M_t, eigvals_only=True)[6:12]
    lam_e = sla.eigh(K_e, M_e, eigvals_only=True)[6:12]
    np.testing.assert_allclose(np.sqrt(lam_t), np.sqrt(lam_e), rtol=1e-6)


def _slope(h, err):
    return np.polyfit(np.log(h), np.log(err), 1)[0]


def test_convergence_rate_euler():
    """Free–free mode 3 error vs h (8..64 elements) for Hermite cubics: slope in [3.7, 4.3]."""
    ne_list = np.array([8, 16, 32, 64])
    err = []
    for ne in ne_list:
        x, p = uniform_euler(int(ne))
        idx = plane_dofs(x.size, XZ)
        K, M = beam.assemble(x, p, 'euler')
        lam = sla.eigh(sub(K, idx), sub(M, idx), eigvals_only=True)
        exact = BETA_FREE[2] ** 2 * np.sqrt(4.0e4 / (12.0 * 2.0 ** 4))
        err.append(np.sqrt(lam[4]) / exact - 1)
    slope = _slope(2.0 / ne_list, np.array(err))
    assert 3.7 <= slope <= 4.3, slope


def test_convergence_rate_timoshenko():
    """
    Hinged–hinged Timoshenko, mode 1 error vs h.

    Thick beam (L/r = 10, h ≤ r): the IIE has 2 DOFs per node for 2 fields and converges
    as h² once h is below the shear length; slope in [1.8, 2.3].
    Slender beam (L/r = 1000, h ≫ r, 4..32 elements): the Hermite rate returns, slope in
    [3.7, 4.3].
    """
    for slen, ne_list, band in ((10.0, np.array([8, 16, 32, 64]), (1.8, 2.3)),
                                (1000.0, np.array([4, 8, 16, 32]), (3.7, 4.3))):
        err = []
        for ne in ne_list:
            lam, c = hinged_fe(int(ne), slen)
            exact = hinged_timoshenko_exact(c['EI'], c['GA'], c['m'], c['rI'], 1.0, 3)[0]
            err.append(np.sqrt(lam[0] / exact) - 1)
        slope = _slope(1.0 / ne_list, np.array(err))
        assert band[0] <= slope <= band[1], (slen, slope, err)


@pytest.mark.parametrize('model', ['euler', 'timoshenko'])
def test_eigen_residual(model):
    """‖Kφ − λMφ‖ below 1e-13 (‖K‖ + λ‖M‖)‖φ‖ and below 1e-7 ‖Kφ‖, modes 7–30."""
    p, _ = circular_section(1.0, 12.0, 30)
    x = np.linspace(0.0, 1.0, 31)
    K, M = beam.assemble(x, p, model)
    lam, phi = sla.eigh(K, M)
    nk, nm = np.linalg.norm(K, 2), np.linalg.norm(M, 2)
    for j in range(6, 30):
        r = np.linalg.norm(K @ phi[:, j] - lam[j] * (M @ phi[:, j]))
        # backward error (scale of K spans EA to EI/h²) and relative to ‖Kφ‖
        assert r < 1e-13 * (nk + lam[j] * nm) * np.linalg.norm(phi[:, j])
        assert r < 1e-7 * np.linalg.norm(K @ phi[:, j])


# ------------------------------------------------------------------------------------------
# invariants and mass properties
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize('model', ['euler', 'timoshenko'])
def test_rigid_null_space_symmetry_positive_mass(model):
    rng = np.random.default_rng(1)
    ne = 9
    x = np.cumsum(np.r_[-1.0, rng.uniform(0.1, 0.4, ne)])        # non-uniform mesh
    v = lambda lo, hi: rng.uniform(lo, hi, ne)                    # noqa: E731
    p = BeamProperties(EA=v(1e6, 2e6), EIy=v(1e4, 2e4), EIz=v(1e4, 3e4), GAy=v(1e5, 3e5),
                       GAz=v(1e5, 3e5), GJ=v(5e3, 8e3), mass=v(5, 10), rot_y=v(0.01, 0.1),
                       rot_z=v(0.01, 0.1), polar=v(0.02, 0.2))
    lumped = [LumpedMass(3, 4.0, 0.1, 0.2, 0.3)]
    K, M = beam.assemble(x, p, model, lumped)
    T = rigid_shapes(x, origin_x=0.3)
    assert np.linalg.norm(K @ T) < 1e-12 * np.linalg.norm(K) * np.linalg.norm(T)
    assert np.array_equal(K, K.T) and np.array_equal(M, M.T)
    sla.cholesky(M)                                               # raises if not PD
    lam = sla.eigh(K, M, eigvals_only=True)
    assert np.all(np.abs(lam[:6]) < 1e-9 * lam[6])
    assert lam[6] > 0


@pytest.mark.parametrize('model, rot', [('euler', False), ('timoshenko', True)])
def test_rigid_mass_properties_closed_form(model, rot):
    L, x0, ne = 4.0, -1.0, 16
    m, rot_y, rot_z, polar = 7.0, 0.05, 0.08, 0.11
    p = BeamProperties.uniform(ne, EA=1e6, EIy=1e4, EIz=1e4, GAy=1e5, GAz=1e5, GJ=1e4,
                               mass=m, rot_y=rot_y, rot_z=rot_z, polar=polar)
    x = np.linspace(x0, x0 + L, ne + 1)
    lumped = [LumpedMass(0, 3.0, 0.2, 0.3, 0.4), LumpedMass(12, 5.0, Iyy=0.6)]
    K, M = beam.assemble(x, p, model, lumped)
    mass_cf = m * L + 8.0
    xcg_cf = (m * L * (x0 + L / 2) + 3.0 * x[0] + 5.0 * x[12]) / mass_cf
    ixx = polar * L + 0.2
    bend = (m * L ** 3 / 12 + m * L * (x0 + L / 2 - xcg_cf) ** 2
            + 3.0 * (x[0] - xcg_cf) ** 2 + 5.0 * (x[12] - xcg_cf) ** 2)
    iyy = bend + (rot_y * L if rot else 0.0) + 0.3 + 0.6
    izz = bend + (rot_z * L if rot else 0.0) + 0.4
    assert beam.total_mass(M, x) == pytest.approx(mass_cf, rel=1e-13)
    mass, xcg, J = beam.rigid_mass_properties(M, x)
    assert mass == pytest.approx(mass_cf, rel=1e-13)
    assert xcg == pytest.approx(xcg_cf, rel=1e-12)
    np.testing.assert_allclose(J, np.diag([ixx, iyy, izz]), rtol=1e-12, atol=1e-12 * iyy)


def test_distributed_mass_matrix_translational_only():
    ne = 10
    x, p = uniform_euler(ne, L=3.0, x0=0.0, rot_y=0.0, rot_z=0.0)
    lam = np.linspace(1.0, 2.0, ne)
    D = beam.distributed_mass_matrix(x, lam, 'euler')
    # equals M of a beam with mass = λ, without its torsional inertia
    p2 = BeamProperties.uniform(ne, EA=1, EIy=1, EIz=1, GJ=1, mass=1.0, polar=1.0)
    p2 = BeamProperties(**{**p2.__dict__, 'mass': lam})
    _, M = beam.assemble(x, p2, 'euler')
    rx = 6 * np.arange(x.size) + 3
    M[rx, :] = 0.0
    M[:, rx] = 0.0
    np.testing.assert_allclose(D, M, rtol=1e-13, atol=1e-15)
    T = rigid_shapes(x)
    h = np.diff(x)
    xm = 0.5 * (x[1:] + x[:-1])
    R = T.T @ D @ T
    np.testing.assert_allclose(np.diag(R[:3, :3]), np.sum(lam * h), rtol=1e-13)
    # pitch: ∫λ x² dx exactly (piecewise constant λ)
    np.testing.assert_allclose(R[4, 4], np.sum(lam * (h * xm ** 2 + h ** 3 / 12)), rtol=1e-13)
    # Timoshenko version: same resultant for a uniform load (buoyancy ρ g A)
    pt, _ = circular_section(3.0, 10.0, ne)
    Dt = beam.distributed_mass_matrix(x, lam, 'timoshenko', pt)
    f = Dt @ T[:, 2] * 9.81
    np.testing.assert_allclose(T.T @ f, [0, 0, 9.81 * np.sum(lam * h),
                                         0, -9.81 * np.sum(lam * h * xm), 0],
                               rtol=1e-12, atol=1e-10)


# ------------------------------------------------------------------------------------------
# interpolation and loads
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize('model', ['euler', 'timoshenko'])
def test_interpolation_reproduces_rigid_motion(model):
    p, _ = circular_section(2.0, 10.0, 7)
    x = np.linspace(-0.5, 1.5, 8)
    xq = np.r_[x[0], np.random.default_rng(2).uniform(x[0], x[-1], 25), x[3], x[-1]]
    F = beam.interpolate(x, xq, model, p)
    a = 0.2
    T = rigid_shapes(x, origin_x=a)
    d = xq - a
    expect = {
        'surge': dict(u=1), 'sway': dict(v=1, dv=0), 'heave': dict(w=1, dw=0),
        'roll': dict(rx=1), 'pitch': dict(w=-d, dw=-1, ry=1), 'yaw': dict(v=d, dv=1, rz=1),
    }
    for j, name in enumerate(RIGID_DOFS):
        for key in beam.FIELDS:
            want = np.broadcast_to(np.asarray(expect[name].get(key, 0.0), float), xq.shape)
            np.testing.assert_allclose(F[key] @ T[:, j], want, atol=1e-13, err_msg=f'{name} {key}')


def test_interpolation_exact_for_cubic_euler():
    x = np.array([0.0, 0.3, 0.45, 1.0, 1.7])
    c_w = np.array([0.1, -0.4, 0.7, -0.3])          # w = Σ c_k x^k
    c_v = np.array([-0.2, 0.5, 0.2, 0.6])
    c_u, c_r = np.array([0.3, -1.2]), np.array([-0.1, 0.8])
    P = np.polynomial.polynomial
    q = np.zeros(6 * x.size)
    q[0::6], q[3::6] = P.polyval(x, c_u), P.polyval(x, c_r)
    q[1::6], q[5::6] = P.polyval(x, c_v), P.polyval(x, P.polyder(c_v))
    q[2::6], q[4::6] = P.polyval(x, c_w), -P.polyval(x, P.polyder(c_w))
    xq = np.linspace(0.0, 1.7, 41)
    F = beam.interpolate(x, xq, 'euler')
    want = dict(u=P.polyval(xq, c_u), rx=P.polyval(xq, c_r), v=P.polyval(xq, c_v),
                dv=P.polyval(xq, P.polyder(c_v)), rz=P.polyval(xq, P.polyder(c_v)),
                w=P.polyval(xq, c_w), dw=P.polyval(xq, P.polyder(c_w)),
                ry=-P.polyval(xq, P.polyder(c_w)))
    for key, val in want.items():
        np.testing.assert_allclose(F[key] @ q, val, atol=1e-13, err_msg=key)


@pytest.mark.parametrize('model', ['euler', 'timoshenko'])
def test_point_load_resultant_about_any_point(model):
    rng = np.random.default_rng(3)
    p, _ = circular_section(2.0, 10.0, 6)
    x = np.linspace(0.0, 2.0, 7)
    for xl in (0.0, 0.77, 1.0, 2.0):
        P = beam.point_load_matrix(x, xl, model, p)
        assert P.shape == (42, 6)
        F = rng.normal(size=6)
        for a in (-1.0, 0.0, 0.9, 3.0):
            d = xl - a
            want = F.copy()
            want[4] += -d * F[2]          # (d e_x) × F, y component
            want[5] += d * F[1]           # z component
            np.testing.assert_allclose(rigid_shapes(x, a).T @ (P @ F), want, atol=1e-13)


@pytest.mark.parametrize('model', ['euler', 'timoshenko'])
def test_cantilever_static_exact_and_signs(model):
    """
    Check exact cantilever statics and signs.

    Clamped at x = 0; w, v, section rotations and slopes exact (1e-10 of the tip
    deflection) at stations outside the loaded element, for a load between nodes (exact
    Timoshenko statics: w = P/EI (a x²/2 − x³/6) + P x/κGA for x ≤ a); tip moments My, Mz
    give ry = My x/EI, rz = Mz x/EI (sign conventions of both planes).
    """
    L, ne = 1.0, 8
    p, c = circular_section(L, 8.0, ne)
    EI, GA = c['EI'], (c['GA'] if model == 'timoshenko' else np.inf)
    x = np.linspace(0.0, L, ne + 1)
    K, _ = beam.assemble(x, p, model)
    free = np.arange(6, 6 * x.size)
    a, Pz, Py = 0.43, 1.0e5, -2.0e5                          # load between nodes 3 and 4
    f = beam.point_load_matrix(x, a, model, p) @ np.array([0, Py, Pz, 0, 0, 0])
    q = np.zeros(6 * x.size)
    q[free] = np.linalg.solve(sub(K, free), f[free])
    xq = np.r_[np.linspace(0, 0.37, 7), np.linspace(0.5, 1.0, 9)]    # outside loaded element

    def exact(P, s):
        s = np.asarray(s)
        inner = P / EI * (a * s ** 2 / 2 - s ** 3 / 6) + P * s / GA
        th_in = P / EI * (a * s - s ** 2 / 2)
        wa = P * a ** 3 / (3 * EI) + P * a / GA
        tha = P * a ** 2 / (2 * EI)
        w = np.where(s <= a, inner, wa + tha * (s - a))
        theta = np.where(s <= a, th_in, tha)
        slope = theta + np.where(s <= a, P / GA, 0.0)      # w' = θ + shear strain
        return w, theta, slope

    F = beam.interpolate(x, xq, model, p)
    w_ex, thw, sw = exact(Pz, xq)
    v_ex, thv, sv = exact(Py, xq)
    scale = abs(exact(Py, L)[0])
    np.testing.assert_allclose(F['w'] @ q, w_ex, atol=1e-10 * scale)
    np.testing.assert_allclose(F['ry'] @ q, -thw, atol=1e-10 * scale)
    np.testing.assert_allclose(F['v'] @ q, v_ex, atol=1e-10 * scale)
    np.testing.assert_allclose(F['rz'] @ q, thv, atol=1e-10 * scale)
    np.testing.assert_allclose(F['dw'] @ q, sw, atol=1e-10 * scale)
    np.testing.assert_allclose(F['dv'] @ q, sv, atol=1e-10 * scale)
    # tip moments
    f = beam.point_load_matrix(x, L, model, p) @ np.array([0, 0, 0, 0, 300.0, -500.0])
    q[free] = np.linalg.solve(sub(K, free), f[free])
    F = beam.interpolate(x, x, model, p)
    np.testing.assert_allclose(F['ry'] @ q, 300.0 * x / EI, rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(F['w'] @ q, -300.0 * x ** 2 / (2 * EI), rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(F['rz'] @ q, -500.0 * x / EI, rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(F['v'] @ q, -500.0 * x ** 2 / (2 * EI), rtol=1e-10, atol=1e-16)


# ------------------------------------------------------------------------------------------
# validation
# ------------------------------------------------------------------------------------------

def test_invalid_inputs_raise_value_error():
    x, p = uniform_euler(4)
    with pytest.raises(ValueError, match='EIy'):
        BeamProperties.uniform(3, EA=1, EIy=-1, EIz=1, GJ=1, mass=1, polar=1)
    with pytest.raises(ValueError, match='mass'):
        BeamProperties(EA=[1, 1], EIy=[1, 1], EIz=[1, 1], GAy=None, GAz=None, GJ=[1, 1],
                       mass=[1, 1, 1], rot_y=[0, 0], rot_z=[0, 0], polar=[1, 1])
    with pytest.raises(ValueError, match='rot_z'):
        BeamProperties.uniform(2, EA=1, EIy=1, EIz=1, GJ=1, mass=1, polar=1, rot_z=np.nan)
    with pytest.raises(ValueError, match='model'):
        beam.assemble(x, p, 'rayleigh')
    with pytest.raises(ValueError, match='GAy'):
        beam.assemble(x, p, 'timoshenko')
    with pytest.raises(ValueError, match='outside'):
        beam.interpolate(x, [x[-1] + 0.01], 'euler')
    with pytest.raises(ValueError, match='increasing'):
        beam.assemble(x[::-1], p)
    with pytest.raises(ValueError, match='n_elem'):
        beam.assemble(x[:-1], p)
    with pytest.raises(ValueError, match='node'):
        beam.assemble(x, p, lumped=[LumpedMass(9, 1.0)])
    with pytest.raises(ValueError, match='props'):
        beam.interpolate(x, [0.0], 'timoshenko')


# ------------------------------------------------------------------------------------------
# masses off the axis (ballast)
# ------------------------------------------------------------------------------------------

def test_eccentric_lumped_mass_closed_forms():
    """Total mass, first moment m z_G and the cg inertia of beam + ballast, by hand."""
    x, p = uniform_euler(10)
    m_b, z_b, node = 7.0, -0.08, 3
    K0, M0 = beam.assemble(x, p, 'euler')
    K1, M1 = beam.assemble(x, p, 'euler', [LumpedMass(node=node, mass=m_b, z=z_b)])
    np.testing.assert_array_equal(K0, K1)
    m0, r0, I0 = beam.mass_properties(M0, x)
    m1, r1, I1 = beam.mass_properties(M1, x)
    assert m1 == pytest.approx(m0 + m_b, rel=1e-14)
    x_b = x[node]
    r_exp = np.array([(m0 * r0[0] + m_b * x_b) / m1, 0.0, m_b * z_b / m1])
    np.testing.assert_allclose(r1, r_exp, rtol=0, atol=1e-14)
    # parallel axis: each part's inertia moved from its own cg to the combined one
    d0, db = r0 - r1, np.array([x_b, 0.0, z_b]) - r1
    pa = (lambda m, d: m * (d @ d * np.eye(3) - np.outer(d, d)))
    np.testing.assert_allclose(I1, I0 + pa(m0, d0) + pa(m_b, db), rtol=1e-12, atol=1e-12)
    # Fossen's coupling blocks of the rigid mass about the origin
    T = rigid_shapes(x)
    mrr = T.T @ M1 @ T
    assert mrr[0, 4] == pytest.approx(m1 * r1[2], rel=1e-13)        # surge-pitch  m z_G
    assert mrr[1, 3] == pytest.approx(-m1 * r1[2], rel=1e-13)       # sway-roll   -m z_G


def test_zero_offset_lumped_mass_is_identical_to_before():
    x, p = uniform_euler(8)
    _, Ma = beam.assemble(x, p, 'euler', [LumpedMass(node=2, mass=3.0)])
    _, Mb = beam.assemble(x, p, 'euler', [LumpedMass(node=2, mass=3.0, z=0.0)])
    np.testing.assert_array_equal(Ma, Mb)
    m, x_cg, inertia = beam.rigid_mass_properties(Ma, x)
    m2, r, inertia2 = beam.mass_properties(Ma, x)
    assert m2 == m and r[0] == pytest.approx(x_cg, abs=1e-15) and r[2] == 0.0
    np.testing.assert_allclose(inertia2, inertia, rtol=1e-12, atol=1e-12)


def test_eccentric_point_moves_rigidly_with_its_section():
    """G q = (u + ry z, v - rx z, w): the kinetic energy of a rigid rotation is exact."""
    x, p = uniform_euler(4)
    z = 0.3
    _, M0 = beam.assemble(x, p, 'euler')
    _, M1 = beam.assemble(x, p, 'euler', [LumpedMass(node=1, mass=2.0, z=z)])
    T = rigid_shapes(x)
    for j, axis in ((3, np.array([1.0, 0, 0])), (4, np.array([0, 1.0, 0]))):
        q = T[:, j]
        r = np.array([x[1], 0.0, z])
        v = np.cross(axis, r)
        assert q @ (M1 - M0) @ q == pytest.approx(2.0 * v @ v, rel=1e-14)

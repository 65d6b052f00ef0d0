"""
Fossen 6-DOF rigid body with added mass: closed forms, invariants and convergence.

Conventions: FLU body frame at the centre of mass, ENU world, q = [x, y, z, w].
"""
from __future__ import annotations

import dataclasses
import math

from hydroelastic_ros.core.dynamics import rigid
from hydroelastic_ros.core.dynamics.rigid import (accelerations, coriolis_added, coriolis_rb,
                                                  damping, kinematics, kinetic_energy, mass_matrix,
                                                  munk_moment, restoring, RigidBodyModel,
                                                  rkmk4_step, skew)
import numpy as np
import pytest
from scipy.linalg import solve

MASS = 100.0
INERTIA = np.diag([2.0, 30.0, 30.0])
A11, A22, A55, A26, A35 = 5.0, 90.0, 20.0, 4.0, -4.0
NU0 = np.array([1.0, 0.3, -0.2, 0.5, 0.2, -0.3])
Q0 = np.array([0.0, 0.0, 0.0, 1.0])


def spheroid_added_mass(coupled: bool = True) -> np.ndarray:
    """
    Return a spheroid-like M_A: A11 ≠ A22 = A33, A44 = 0, A55 = A66.

    If coupled, also the sway–yaw / heave–pitch couplings of an origin off the centre of the
    fluid body (A35 = -A26 by the body's symmetry about x).
    """
    A = np.diag([A11, A22, A22, 0.0, A55, A55])
    if coupled:
        A[1, 5] = A[5, 1] = A26
        A[2, 4] = A[4, 2] = A35
    return A


def model(**kw) -> RigidBodyModel:
    args = dict(mass=MASS, inertia=INERTIA, added_mass=spheroid_added_mass(), gravity=0.0,
                displaced_mass=MASS)
    args.update(kw)
    return RigidBodyModel(**args)


def simulate(mdl, nu0, tau, dt, steps, q0=Q0, p0=(0.0, 0.0, 0.0)):
    p, q, nu = np.array(p0, float), np.array(q0, float), np.array(nu0, float)
    for _ in range(steps):
        p, q, nu = rkmk4_step(mdl, p, q, nu, tau, dt)
    return p, q, nu


def test_core_imports_numpy_scipy_only():
    # the import check proper runs in a fresh interpreter in test/test_layering.py
    src = open(rigid.__file__, encoding='utf-8').read()
    assert 'rclpy' not in src and 'import yaml' not in src


def test_kinetic_energy_conserved_and_a_non_skew_c_a_is_not():
    """
    No damping, no gravity: T = ½νᵀMν constant under RK4 to < 1e-9 over 10 s, dt = 1 ms.

    Bound: RK4 global error ~ C (Ω dt)⁴ Ω t with Ω ~ |ν₂| + |M⁻¹||h| ~ 1 s⁻¹ here, so
    ~1e-12·10 = 1e-11 for the state; the energy error is of the same order; 1e-9 leaves two
    orders of margin while a dissipative/injecting error (a non-skew C_A) is O(1e-2).
    """
    mdl = model()
    e0 = kinetic_energy(mdl, NU0)
    _, _, nu = simulate(mdl, NU0, np.zeros(6), 1e-3, 10_000)
    drift = abs(kinetic_energy(mdl, nu) - e0) / e0
    print(f'relative kinetic-energy drift, 10 s at 1 ms: {drift:.2e}')
    assert drift < 1e-9
    assert np.max(np.abs(nu - NU0)) > 0.05          # the motion is genuinely non-trivial

    # the same integrator in numpy, with C_A correct and with its upper-right block dropped
    M = mass_matrix(mdl)

    def c_a_bad(nu_):
        C = coriolis_added(mdl, nu_)
        C[:3, 3:] = 0.0                            # a classic transcription error: not skew
        return C

    def run(c_a, steps=2000, dt=1e-3):
        nu_ = NU0.copy()

        def f(x):
            return solve(M, -(coriolis_rb(mdl, x) + c_a(x)) @ x, assume_a='pos')
        for _ in range(steps):
            k1 = f(nu_)
            k2 = f(nu_ + 0.5 * dt * k1)
            k3 = f(nu_ + 0.5 * dt * k2)
            k4 = f(nu_ + dt * k3)
            nu_ = nu_ + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return abs(kinetic_energy(mdl, nu_) - e0) / e0

    good = run(lambda x: coriolis_added(mdl, x))
    bad = run(c_a_bad)
    print(f'2 s drift: skew C_A {good:.1e}, non-skew C_A {bad:.1e}')
    assert good < 1e-9
    assert bad > 1e-4


def test_coriolis_matrices_skew_symmetric_and_workless():
    mdl = model()
    rng = np.random.default_rng(11)
    for _ in range(20):
        nu = rng.normal(size=6) * 2.0
        for C in (coriolis_rb(mdl, nu), coriolis_added(mdl, nu)):
            np.testing.assert_allclose(C, -C.T, atol=0.0)
            assert abs(nu @ C @ nu) <= 1e-12 * np.abs(C).max() * (nu @ nu)
        # C_RB from M_RB equals Fossen's eq. 6.43 form with r_g = 0
        S = rigid.skew
        ref = np.block([[np.zeros((3, 3)), -MASS * S(nu[:3])],
                        [-MASS * S(nu[:3]), -S(INERTIA @ nu[3:])]])
        np.testing.assert_allclose(coriolis_rb(mdl, nu), ref, atol=1e-12)


def test_accelerations_match_matrix_form():
    mdl = model(gravity=9.80665, displaced_mass=103.0, r_b=[0.01, -0.02, 0.05],
                linear_damping=np.diag([1.0, 2.0, 3.0, 0.4, 0.5, 0.6]) + 0.1,
                quadratic_damping=[3.0, 4.0, 5.0, 0.1, 0.2, 0.3])
    rng = np.random.default_rng(5)
    for _ in range(10):
        nu, tau = rng.normal(size=(2, 6))
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        rhs = tau - (coriolis_rb(mdl, nu) + coriolis_added(mdl, nu) + damping(mdl, nu)) @ nu \
            - restoring(mdl, q)
        np.testing.assert_allclose(accelerations(mdl, q, nu, tau), solve(mass_matrix(mdl), rhs),
                                   rtol=1e-12, atol=1e-14)


def test_surge_thrust_from_rest():
    F, T, dt = 50.0, 2.0, 1e-3
    mdl = model()
    expected = F / (MASS + A11)
    acc = accelerations(mdl, Q0, np.zeros(6), [F, 0, 0, 0, 0, 0])
    assert abs(acc[0] - expected) <= 1e-3 * expected
    np.testing.assert_allclose(acc[1:], 0.0, atol=1e-15)
    p, q, nu = simulate(mdl, np.zeros(6), np.array([F, 0, 0, 0, 0, 0]), dt, int(T / dt))
    print(f'u(T) rel error {abs(nu[0] - expected * T) / (expected * T):.1e}, '
          f'x(T) rel error {abs(p[0] - 0.5 * expected * T**2) / (0.5 * expected * T**2):.1e}')
    assert abs(nu[0] - expected * T) <= 1e-3 * expected * T
    assert abs(p[0] - 0.5 * expected * T ** 2) <= 1e-3 * 0.5 * expected * T ** 2
    np.testing.assert_allclose(nu[1:], 0.0, atol=1e-14)


def test_heave_force_through_origin_couples_into_pitch():
    """ẇ = F J/(m'J - A35²), q̇ = -F A35/(m'J - A35²), m' = m + A33, J = I_yy + A55."""
    F = 10.0
    mdl = model()
    m_, J = MASS + A22, INERTIA[1, 1] + A55
    det = m_ * J - A35 ** 2
    wdot, qdot = F * J / det, -F * A35 / det
    acc = accelerations(mdl, Q0, np.zeros(6), [0, 0, F, 0, 0, 0])
    np.testing.assert_allclose(acc[[2, 4]], [wdot, qdot], rtol=1e-12)
    np.testing.assert_allclose(acc[[0, 1, 3, 5]], 0.0, atol=1e-15)
    # simulated response over 20 ms: ν(t) = ν̇₀ t + O(t³) (C(ν)ν is quadratic in ν ~ t)
    t = 0.02
    _, q, nu = simulate(mdl, np.zeros(6), np.array([0, 0, F, 0, 0, 0]), 1e-3, 20)
    rel = np.abs(nu[[2, 4]] - np.array([wdot, qdot]) * t) / np.abs(np.array([wdot, qdot]) * t)
    theta = 2 * math.atan2(q[1], q[3])
    print(f'heave/pitch rate rel. deviation from ν̇₀t after 20 ms: {rel}; '
          f'θ/(½q̇t²) - 1 = {theta / (0.5 * qdot * t * t) - 1:.1e}')
    assert np.all(rel < 1e-4)
    assert abs(theta / (0.5 * qdot * t * t) - 1) < 1e-4


@pytest.mark.parametrize('u, w', [(2.0, 0.5), (1.0, -0.3), (-1.5, 0.4)])
def test_munk_moment_closed_form(u, w):
    """Pitch moment (A33 - A11) u w (+y of FLU; positive = nose down); other components 0."""
    mdl = model()
    nu = np.array([u, 0.0, w, 0.0, 0.0, 0.0])
    mom = munk_moment(mdl, nu)
    np.testing.assert_allclose(mom, [0.0, (A22 - A11) * u * w, 0.0], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(mom, -(coriolis_added(mdl, nu) @ nu)[3:], rtol=1e-14)
    # destabilising: for u > 0, w > 0 the moment turns +x toward -z, away from the velocity
    if u > 0 and w > 0:
        assert mom[1] > 0


def test_hydrostatic_pitch_restoring_and_oscillation_frequency():
    """
    Neutral buoyancy, r_b = (0, 0, z_b): moment -ρVg z_b sin θ and small-angle frequency.

    The frequency is √(ρVg z_b/(I_yy + A55)) (A35 = 0 here; with heave–pitch coupling the
    inertia would be I_yy + A55 - A35²/(m + A33)).
    """
    g, zb = 9.80665, 0.05
    mdl = model(added_mass=spheroid_added_mass(coupled=False), gravity=g, r_b=[0, 0, zb])
    B = MASS * g
    for th in (0.1, -0.4, 1.0):
        qt = np.array([0.0, math.sin(th / 2), 0.0, math.cos(th / 2)])
        gq = restoring(mdl, qt)
        np.testing.assert_allclose(-gq, [0, 0, 0, 0, -B * zb * math.sin(th), 0], atol=1e-12)
    wn = math.sqrt(B * zb / (INERTIA[1, 1] + A55))
    th0, dt, T = 0.01, 5e-3, 8 * 2 * math.pi / wn
    p, q, nu = np.zeros(3), np.array([0.0, math.sin(th0 / 2), 0.0, math.cos(th0 / 2)]), np.zeros(6)
    ts, ths = [], []
    for k in range(int(T / dt)):
        p, q, nu = rkmk4_step(mdl, p, q, nu, np.zeros(6), dt)
        ts.append((k + 1) * dt)
        ths.append(2 * math.atan2(q[1], q[3]))
    ths = np.array(ths)
    idx = np.nonzero(np.sign(ths[:-1]) != np.sign(ths[1:]))[0]
    cross = [ts[i] - ths[i] * dt / (ths[i + 1] - ths[i]) for i in idx]
    period = 2 * (cross[-1] - cross[0]) / (len(cross) - 1)
    err = abs(2 * math.pi / period - wn) / wn
    print(f'pitch frequency {2 * math.pi / period:.6f} vs {wn:.6f} rad/s: rel err {err:.1e}')
    assert err < 5e-3
    assert np.max(np.abs(ths)) < th0 * 1.0001            # no energy gain


def _full_model():
    return model(gravity=9.80665, displaced_mass=95.0, r_b=[0.02, 0.0, 0.06],
                 linear_damping=np.diag([2.0, 20.0, 20.0, 0.5, 5.0, 5.0]))


def test_convergence_order_four():
    """Error at T = 2 s vs a dt/16 reference for dt = 0.04, 0.02, 0.01; slope in 3.7–4.3."""
    mdl = _full_model()
    tau = np.array([20.0, 1.0, -2.0, 0.3, 0.5, -0.4])
    T, dts = 2.0, np.array([0.04, 0.02, 0.01])
    ref = np.concatenate(simulate(mdl, NU0, tau, dts[0] / 16, int(round(T * 16 / dts[0]))))
    errs = []
    for dt in dts:
        y = np.concatenate(simulate(mdl, NU0, tau, dt, int(round(T / dt))))
        errs.append(np.max(np.abs(y - ref)))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    print(f'errors {errs}, slope {slope:.3f}')
    assert 3.7 <= slope <= 4.3


def test_quaternion_stays_unit_and_pure_yaw_heading():
    mdl = _full_model()
    q0 = np.array([0.1, -0.2, 0.3, 0.9])
    p, q, nu = np.zeros(3), q0 / np.linalg.norm(q0), NU0 * 2
    worst = 0.0
    for _ in range(5000):
        p, q, nu = rkmk4_step(mdl, p, q, nu, np.array([5.0, 0, 0, 1.0, 0, 0]), 2e-3)
        worst = max(worst, abs(float(q @ q) - 1.0))
    print(f'max | |q|² - 1 | over 5000 steps: {worst:.1e}')
    assert worst < 1e-12
    # pure yaw rate on a body without sway-yaw coupling is a steady motion: ψ = r t
    mdl = model(added_mass=spheroid_added_mass(coupled=False))
    r, T, dt = 0.3, 10.0, 1e-3
    _, q, nu = simulate(mdl, [0, 0, 0, 0, 0, r], np.zeros(6), dt, int(T / dt))
    psi = r * T
    np.testing.assert_allclose(q, [0.0, 0.0, math.sin(psi / 2), math.cos(psi / 2)], atol=1e-12)
    np.testing.assert_allclose(nu, [0, 0, 0, 0, 0, r], atol=1e-14)


def test_kinematics_rotate_body_velocity_into_world():
    # yaw by +90°: body x (forward) points to world +y (ENU); body z stays up
    q = np.array([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)])
    pd, qd = kinematics(q, [1.0, 0.0, 2.0, 0.0, 0.0, 0.5])
    np.testing.assert_allclose(pd, [0.0, 1.0, 2.0], atol=1e-15)
    # q̇ = ½ q ⊗ (0, 0, r, 0)
    np.testing.assert_allclose(qd, 0.5 * 0.5 * np.array([0, 0, q[3], -q[2]]), atol=1e-15)


def test_damping_dissipates():
    mdl = model(linear_damping=np.diag([1.0, 2, 3, 0.1, 0.2, 0.3]),
                quadratic_damping=[5.0, 5, 5, 1, 1, 1])
    D = damping(mdl, NU0)
    np.testing.assert_allclose(np.diag(D),
                               [1 + 5, 2 + 1.5, 3 + 1, 0.1 + 0.5, 0.2 + 0.2, 0.3 + 0.3])
    e = [kinetic_energy(mdl, NU0)]
    p, q, nu = np.zeros(3), Q0, NU0
    for _ in range(200):
        p, q, nu = rkmk4_step(mdl, p, q, nu, np.zeros(6), 1e-2)
        e.append(kinetic_energy(mdl, nu))
    assert np.all(np.diff(e) < 0)


@pytest.mark.parametrize('kw, word', [
    (dict(mass=-1.0), 'mass'),
    (dict(inertia=np.eye(2)), 'inertia'),
    (dict(inertia=np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]])), 'inertia'),
    (dict(inertia=np.diag([1.0, -1.0, 1.0])), 'inertia'),
    (dict(added_mass=np.full((6, 6), np.nan)), 'added_mass'),
    (dict(added_mass=-200.0 * np.eye(6)), 'mass matrix'),
    (dict(quadratic_damping=[-1.0, 0, 0, 0, 0, 0]), 'quadratic_damping'),
    (dict(linear_damping=np.eye(3)), 'linear_damping'),
    (dict(gravity=-9.8), 'gravity'),
    (dict(displaced_mass=float('inf')), 'displaced_mass'),
    (dict(r_b=[0.0, 0.0]), 'r_b'),
])
def test_invalid_model_names_the_quantity(kw, word):
    with pytest.raises(ValueError, match=word):
        model(**kw)


def test_invalid_state_inputs():
    mdl = model()
    with pytest.raises(ValueError, match='nu'):
        rkmk4_step(mdl, np.zeros(3), Q0, np.zeros(5), np.zeros(6), 1e-3)
    with pytest.raises(ValueError, match='dt'):
        rkmk4_step(mdl, np.zeros(3), Q0, np.zeros(6), np.zeros(6), 0.0)
    with pytest.raises(ValueError, match='q'):
        accelerations(mdl, np.zeros(4), np.zeros(6), np.zeros(6))
    with pytest.raises(dataclasses.FrozenInstanceError):
        mdl.mass = 3.0


# ---------------------------------------------------------------- centre of gravity r_g
def test_zero_r_g_is_bit_identical_to_none():
    a, b = model(), model(r_g=np.zeros(3))
    pa = simulate(a, NU0, np.array([10.0, 1, -2, 0.5, 1, -1]), 0.01, 200)
    pb = simulate(b, NU0, np.array([10.0, 1, -2, 0.5, 1, -1]), 0.01, 200)
    for x, y in zip(pa, pb):
        assert x.tobytes() == y.tobytes()


def test_rigid_inertia_with_r_g_is_fossen_3_44():
    rg = np.array([0.05, -0.02, -0.1])
    mdl = model(r_g=rg)
    S = skew(rg)
    want = np.block([[MASS * np.eye(3), -MASS * S], [MASS * S, INERTIA - MASS * S @ S]])
    assert np.allclose(mdl.M_rb, want, rtol=0, atol=1e-12)
    # the inertia about the origin: parallel-axis theorem, I_o = I_g + m (|r|² I − r rᵀ)
    assert np.allclose(mdl.M_rb[3:, 3:], INERTIA + MASS * (rg @ rg * np.eye(3) - np.outer(rg, rg)))
    # C from the full symmetric M does no work: kinetic energy conserved
    e0 = kinetic_energy(mdl, NU0)
    _, _, nu = simulate(mdl, NU0, np.zeros(6), 1e-3, 3000)
    assert abs(kinetic_energy(mdl, nu) - e0) <= 1e-9 * e0


def test_cg_below_the_origin_restores_pitch_and_roll():
    """W = B, r_b = 0, r_g = (0, 0, −h): restoring moment −W h sin θ (right-hand side)."""
    h = 0.02
    mdl = model(gravity=9.81, r_g=np.array([0.0, 0.0, -h]))
    W = MASS * 9.81
    for axis, i in ((1, 4), (0, 3)):
        th = math.radians(5.0)
        q = np.zeros(4)
        q[axis], q[3] = math.sin(th / 2), math.cos(th / 2)
        m = -restoring(mdl, q)[i]
        assert m == pytest.approx(-W * h * math.sin(th), rel=1e-12)
    # the small-angle pitch period from the metacentric height: ω² = W h / (I_yy + A55)
    q = np.array([0.0, math.sin(0.01), 0.0, math.cos(0.01)])
    dt, n = 0.01, 4000
    p, qq, nu = np.zeros(3), q, np.zeros(6)
    pitch = []
    mdl0 = model(gravity=9.81, r_g=np.array([0.0, 0.0, -h]),
                 added_mass=np.diag([A11, A22, A22, 0.0, A55, A55]))
    for _ in range(n):
        p, qq, nu = rkmk4_step(mdl0, p, qq, nu, np.zeros(6), dt)
        pitch.append(nu[4])
    pitch = np.array(pitch)
    zc = np.nonzero(np.diff(np.sign(pitch)))[0]
    period = 2 * np.mean(np.diff(zc)) * dt
    # pitch about the origin: inertia I_yy + m h² (the cg is off the origin), plus A55
    w2 = W * h / (INERTIA[1, 1] + MASS * h * h + A55)
    assert period == pytest.approx(2 * math.pi / math.sqrt(w2), rel=2e-2)

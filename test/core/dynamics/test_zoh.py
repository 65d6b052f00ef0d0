"""Exact zero-order hold of modal oscillators against closed forms and invariants."""
from __future__ import annotations

from decimal import Decimal, localcontext

from hydroelastic_ros.core.dynamics.zoh import ModalZOH, zoh_transition
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import cont2discrete

ZETAS = [0.0, 0.05, 0.7, 1.0 - 1e-9, 1.0, 1.0 + 1e-9, 1.3, np.sqrt(2.0), 2.0, 7.0, 60.0]
OMEGAS = [1e-3, 0.5, 6.0, 2 * np.pi * 50.0, 2 * np.pi * 400.0]
DTS = [1e-4, 1e-3, 2e-2]


def _grid():
    w, z = np.meshgrid(OMEGAS, ZETAS, indexing='ij')
    return w.ravel(), z.ravel()


def _augmented(w, z, dt):
    return np.array([[0.0, dt, 0.0], [-w * w * dt, -2.0 * z * w * dt, dt], [0.0, 0.0, 0.0]])


def _reference_decimal(w, z, dt, digits=45):
    """Compute exp of the augmented 3×3 matrix by Taylor series in 45-digit decimal arithmetic."""
    with localcontext() as ctx:
        ctx.prec = digits
        W, Z, T = Decimal(float(w)), Decimal(float(z)), Decimal(float(dt))
        A = [[Decimal(0), T, Decimal(0)], [-W * W * T, -2 * Z * W * T, T], [Decimal(0)] * 3]
        E = [[Decimal(int(i == j)) for j in range(3)] for i in range(3)]
        term = [row[:] for row in E]
        for k in range(1, 120):
            term = [[sum(term[i][m] * A[m][j] for m in range(3)) / k for j in range(3)]
                    for i in range(3)]
            E = [[E[i][j] + term[i][j] for j in range(3)] for i in range(3)]
        return (np.array([[float(E[i][j]) for j in range(2)] for i in range(2)]),
                np.array([float(E[0][2]), float(E[1][2])]))


@pytest.mark.parametrize('dt', DTS)
def test_matches_scipy_expm_and_cont2discrete(dt):
    w, z = _grid()
    Phi, Gamma = zoh_transition(w, z, dt)
    worst = 0.0
    for k in range(w.size):
        ref = expm(_augmented(w[k], z[k], dt))
        A = np.array([[0.0, 1.0], [-w[k] ** 2, -2 * z[k] * w[k]]])
        Ad, Bd, *_ = cont2discrete((A, np.array([[0.0], [1.0]]), np.eye(2), np.zeros((2, 1))),
                                   dt, method='zoh')
        # Φ in the energy scaling diag(ω, 1) Φ diag(1/ω, 1) (all entries O(1)); Γ per
        # component relative to its own size, plus a floor at 1e-13 of its natural scale
        # where it vanishes (ωT a multiple of 2π: expm's Γ carries absolute round-off ~ε·ωT)
        sc = np.array([w[k], 1.0])
        for P in (ref[:2, :2], Ad):
            assert np.max(np.abs((Phi[k] - P) * sc[:, None] / sc[None, :])) <= 1e-12
        floor = 1e-13 * np.array([min(dt * dt / 2, 2 / w[k] ** 2), min(dt, 1 / w[k])])
        for i in range(2):
            err = abs(Gamma[k, i] - ref[i, 2]) / (abs(ref[i, 2]) + floor[i] / 1e-12)
            worst = max(worst, err)
            assert err <= 1e-12, (w[k], z[k], i, err)
            assert abs(Gamma[k, i] - Bd[i, 0]) <= 1e-12 * abs(Bd[i, 0]) + floor[i]
    print(f'dt={dt}: worst relative Gamma error vs expm {worst:.2e}')


@pytest.mark.parametrize('w, z, dt', [
    (1e-3, 0.0, 1e-4), (0.5, 1.0, 1e-4), (6.0, 1.0 - 1e-12, 1e-3), (6.0, 1.0 + 1e-12, 1e-3),
    (6.0, 1.0 - 1e-6, 1e-3), (6.0, 1.0 + 1e-6, 1e-3), (300.0, np.sqrt(2.0) * (1 - 1e-9), 1e-3),
    (300.0, np.sqrt(2.0) * (1 + 1e-9), 1e-3), (2.0, 30.0, 1e-3), (2.0, 1.2, 1e-5),
    (1e-2, 1e3, 1e-2), (100.0, 0.3, 3e-2), (100.0, 1.0, 3e-2), (100.0, 5.0, 3e-2)])
def test_componentwise_accuracy_near_critical_and_small_omega_dt(w, z, dt):
    """
    Γ to 1e-14 relative per component, Φ to 1e-15 in the energy scaling.

    Against 45-digit arithmetic. A textbook ``Γ₁ = (1 - Φ₁₁)/ω²`` loses ~log10(1/(ωT)²)
    digits here (8 at ωT = 1e-4).
    """
    Phi, Gamma = zoh_transition([w], [z], dt)
    Pr, Gr = _reference_decimal(w, z, dt)
    sc = np.array([w, 1.0])                     # energy scaling: all entries O(1)
    assert np.max(np.abs((Phi[0] - Pr) * sc[:, None] / sc[None, :])) <= 1e-15
    rel = np.abs(Gamma[0] - Gr) / np.abs(Gr)
    assert np.all(rel <= 1e-14), rel
    naive = (1.0 - Phi[0, 0, 0]) / w ** 2
    print(f'w={w} z={z} dt={dt}: Gamma rel err {rel.max():.1e}, naive Γ1 '
          f'{abs(naive - Gr[0]) / Gr[0]:.1e}')


def _oscillator_exact(w, z, q0, v0, u, t):
    """
    Free + forced response over one hold by the modal (eigenvalue) decomposition.

    Independent of the closed form under test: roots of s² + 2ζω s + ω² in complex
    arithmetic, q = u/ω² + c₁e^{λ₁t} + c₂e^{λ₂t}. Not used at ζ = 1 exactly.
    """
    lam = np.roots([1.0, 2 * z * w, w * w]).astype(complex)
    l1, l2 = lam
    d0 = q0 - u / w ** 2
    c1 = (v0 - l2 * d0) / (l1 - l2)
    c2 = d0 - c1
    q = u / w ** 2 + c1 * np.exp(l1 * t) + c2 * np.exp(l2 * t)
    v = c1 * l1 * np.exp(l1 * t) + c2 * l2 * np.exp(l2 * t)
    return q.real, v.real


def test_against_analytic_forced_oscillator_with_piecewise_constant_input():
    rng = np.random.default_rng(7)
    w = np.array([2.0, 2 * np.pi * 3.0, 2 * np.pi * 40.0, 9.0, 5.0])
    z = np.array([0.0, 0.02, 0.4, 1.7, 0.999])
    dt = 2e-3
    stepper = ModalZOH(w, z, dt)
    q = np.array([0.1, -0.02, 1e-3, 0.3, 0.0])
    qd = np.array([0.0, 0.5, -0.2, 1.0, 0.7])
    qe, qde = q.copy(), qd.copy()
    worst = 0.0
    for _ in range(400):
        u = rng.normal(size=w.size) * w ** 2 * 0.01
        q, qd = stepper.step(q, qd, u)
        for k in range(w.size):
            qe[k], qde[k] = _oscillator_exact(w[k], z[k], qe[k], qde[k], u[k], dt)
        scale = np.maximum(np.abs(qe) * w + np.abs(qde), 1e-3)
        worst = max(worst, np.max((np.abs(q - qe) * w + np.abs(qd - qde)) / scale))
    print(f'worst relative state error over 400 held steps: {worst:.1e}')
    assert worst < 1e-11


def test_unconditionally_stable_at_ten_periods_per_step():
    w = 2 * np.pi * np.array([1.0, 13.0, 250.0])
    for z in (0.0, 1e-3, 0.3, 1.0, 4.0):
        Phi = np.concatenate([zoh_transition([wk], [z], 10.0 * 2 * np.pi / wk)[0] for wk in w])
        rho = np.max(np.abs(np.linalg.eigvals(Phi)), axis=1)
        assert np.all(rho <= 1.0 + 1e-13), (z, rho)
        if z == 0.0:
            np.testing.assert_allclose(rho, 1.0, atol=1e-12)
    # the same step is far outside classical RK4's stability interval |ω dt| <= 2.83
    wdt = 2 * np.pi * 10.0
    rk4 = abs(1 + 1j * wdt + (1j * wdt) ** 2 / 2 + (1j * wdt) ** 3 / 6 + (1j * wdt) ** 4 / 24)
    assert rk4 > 1e5


@pytest.mark.slow
def test_undamped_energy_constant_over_a_million_steps():
    """
    ½(q̇² + ω²q²) to 1e-10 relative over 10⁶ steps at dt = 1 ms (ωT from 0.004 to 2.7).

    Round-off alone is ~1e-16 per step: a determinant error of that size would drift by
    ~1e-10 (secular); the stepper keeps it to ~1e-18 (see ModalZOH), leaving the random
    walk ~1e-16·√N ~ 1e-13.
    """
    w = 2 * np.pi * np.array([0.7, 3.0, 11.0, 47.0, 160.0, 433.0])
    stepper = ModalZOH(w, np.zeros(w.size), 1e-3)
    q = np.cos(np.arange(w.size)) / w
    qd = 0.3 * np.sin(1.0 + np.arange(w.size))
    e0 = 0.5 * (qd ** 2 + w ** 2 * q ** 2)
    a, b, u = np.empty(w.size), np.empty(w.size), np.zeros(w.size)
    for _ in range(500_000):
        stepper.step(q, qd, u, out=(a, b))
        stepper.step(a, b, u, out=(q, qd))
    drift = np.abs(0.5 * (qd ** 2 + w ** 2 * q ** 2) - e0) / e0
    print(f'max relative energy drift after 1e6 steps: {drift.max():.2e}')
    assert np.all(drift < 1e-10), drift


@pytest.mark.parametrize('z', [0.0, 0.1, 1.0, 3.0])
def test_dc_gain_preserved(z):
    w = np.array([0.3, 7.0, 2 * np.pi * 120.0])
    Phi, Gamma = zoh_transition(w, np.full(3, z), 1e-3)
    for k in range(3):
        x_ss = np.linalg.solve(np.eye(2) - Phi[k], Gamma[k])
        np.testing.assert_allclose(x_ss, [1.0 / w[k] ** 2, 0.0], rtol=1e-9,
                                   atol=1e-12 / w[k] ** 2)


@pytest.mark.parametrize('z', [0.0, 0.05, 1.0, 1.0 + 1e-7, 2.5])
def test_poles_are_exp_lambda_dt(z):
    """
    Trace and determinant of Φ are those of exp(λ dt) (works at the double pole ζ = 1).

    Distinct poles are also compared directly.
    """
    w, dt = np.array([1.0, 40.0, 900.0]), 1e-3
    Phi, _ = zoh_transition(w, np.full(3, z), dt)
    for k in range(3):
        lam = np.roots([1.0, 2 * z * w[k], w[k] ** 2]).astype(complex)
        mu = np.exp(lam * dt)
        np.testing.assert_allclose(np.trace(Phi[k]), mu.sum().real, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(np.linalg.det(Phi[k]), np.exp(-2 * z * w[k] * dt), rtol=1e-13)
        if abs(z - 1.0) > 1e-3:
            eig = np.sort_complex(np.linalg.eigvals(Phi[k]))
            np.testing.assert_allclose(eig, np.sort_complex(mu), rtol=1e-12, atol=1e-14)


def test_stepper_equals_transition_and_out_buffers():
    w = 2 * np.pi * np.linspace(5.0, 200.0, 12)
    z = np.linspace(0.0, 1.5, 12)
    s = ModalZOH(w, z, 1e-3)
    rng = np.random.default_rng(3)
    q, qd, u = rng.normal(size=(3, 12))
    qn, qdn = s.step(q, qd, u)
    ref = np.einsum('kij,kj->ki', s.Phi, np.stack([q, qd], axis=1)) + s.Gamma * u[:, None]
    np.testing.assert_allclose(np.stack([qn, qdn], axis=1), ref, rtol=1e-13, atol=1e-13)
    a, b = np.empty(12), np.empty(12)
    ra, rb = s.step(q, qd, u, out=(a, b))
    assert ra is a and rb is b
    np.testing.assert_array_equal(a, qn)
    np.testing.assert_array_equal(b, qdn)


@pytest.mark.parametrize('kwargs, word', [
    (dict(omega=[1.0, 0.0], zeta=[0.1, 0.1], dt=1e-3), 'omega'),
    (dict(omega=[1.0, np.nan], zeta=[0.1, 0.1], dt=1e-3), 'omega'),
    (dict(omega=[1.0, 2.0], zeta=[0.1, -0.1], dt=1e-3), 'zeta'),
    (dict(omega=[1.0, 2.0], zeta=[0.1], dt=1e-3), 'zeta'),
    (dict(omega=[[1.0]], zeta=[[0.1]], dt=1e-3), 'omega'),
    (dict(omega=[1.0], zeta=[0.1], dt=0.0), 'dt'),
    (dict(omega=[1.0], zeta=[0.1], dt='x'), 'dt'),
])
def test_invalid_inputs_name_the_quantity(kwargs, word):
    with pytest.raises(ValueError, match=word):
        zoh_transition(**kwargs)
    with pytest.raises(ValueError, match=word):
        ModalZOH(**kwargs)

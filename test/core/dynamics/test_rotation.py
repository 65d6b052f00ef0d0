"""
The Lie-group (RKMK4) attitude update: order, unit norm at any rate, invariants, no failure.

Regression of issue 7: a constant roll torque of 1e5 N m for 3 s (or 1e3 N m for 20 s)
spun the body up to ~2,500 rad/s and the summed quaternion update raised
``ValueError: q must be a non-zero finite quaternion``.
"""
from __future__ import annotations

import math

from hydroelastic_ros.core.dynamics import fast
from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.rigid import kinetic_energy, RigidBodyModel, rkmk4_step
from hydroelastic_ros.core.dynamics.runner import Runner
from hydroelastic_ros.core.dynamics.state import State
from hydroelastic_ros.core.dynamics.stepper import rotation_matrix, Stepper
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import CASE_A, shipped
import numpy as np
import pytest

FIELDS = ('p', 'q', 'nu', 'eta', 'eta_dot')


def _added_mass() -> np.ndarray:
    A = np.diag([5.0, 90.0, 90.0, 0.0, 20.0, 20.0])
    A[1, 5] = A[5, 1] = 4.0
    A[2, 4] = A[4, 2] = -4.0
    return A


def _model(**kw) -> RigidBodyModel:
    args = dict(mass=100.0, inertia=np.diag([2.0, 30.0, 40.0]), added_mass=_added_mass(),
                gravity=0.0, displaced_mass=100.0)
    args.update(kw)
    return RigidBodyModel(**args)


def _simulate(mdl, nu0, tau, dt, steps, q0=(0.0, 0.0, 0.0, 1.0)):
    p, q, nu = np.zeros(3), np.array(q0, float), np.array(nu0, float)
    for _ in range(steps):
        p, q, nu = rkmk4_step(mdl, p, q, nu, tau, dt)
    return p, q, nu


@pytest.fixture(scope='module')
def basis():
    return load_basis(shipped(CASE_A))


@pytest.fixture(autouse=True)
def _compiled_enabled(monkeypatch):
    monkeypatch.delenv(fast.ENV_DISABLE, raising=False)


def test_fourth_order_with_fast_tumbling():
    """
    Rates of a few rad/s about three unequal axes, gravity, buoyancy and damping.

    Error at T = 2 s against a dt/16 reference for dt = 0.04 … 0.005: the fitted log–log
    slope lies in [3.7, 4.3]. The commutator terms matter: without them, or with the
    wrong sign, the same fit gives 2.0 (checked when the scheme was written).
    """
    mdl = _model(gravity=9.80665, displaced_mass=95.0, r_b=[0.02, 0.0, 0.06],
                 linear_damping=np.diag([2.0, 20.0, 20.0, 0.5, 5.0, 5.0]))
    nu0 = np.array([1.0, 0.3, -0.2, 3.5, 1.2, -2.3])
    tau = np.array([20.0, 1.0, -2.0, 0.3, 0.5, -0.4])
    T, dts = 2.0, np.array([0.04, 0.02, 0.01, 0.005])
    ref = np.concatenate(_simulate(mdl, nu0, tau, dts[-1] / 16, int(round(T * 16 / dts[-1]))))
    errs = [np.max(np.abs(np.concatenate(_simulate(mdl, nu0, tau, dt, int(round(T / dt))))
                          - ref)) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 3.7 <= slope <= 4.3, (errs, slope)


def test_unit_norm_at_ten_thousand_rad_per_s():
    """1e4 rad/s about a tilted axis, 1e5 steps of 1 ms (10 rad per step): |q| = 1 to 1e-15."""
    mdl = _model(added_mass=np.zeros((6, 6)), inertia=np.diag([3.0, 3.0, 3.0]))
    p, q, nu = np.zeros(3), np.array([0.1, -0.2, 0.3, 0.9]), np.zeros(6)
    q /= np.linalg.norm(q)
    nu[3:] = 1e4 * np.array([0.6, 0.0, 0.8])
    worst = 0.0
    for _ in range(100_000):
        p, q, nu = rkmk4_step(mdl, p, q, nu, np.zeros(6), 1e-3)
        worst = max(worst, abs(math.fsum(q * q) - 1.0))
    assert worst <= 1e-15, worst
    # a spherical body spins at a constant rate: the exact update keeps it exactly
    np.testing.assert_allclose(nu[3:], 1e4 * np.array([0.6, 0.0, 0.8]), rtol=1e-12)


def test_torque_free_invariants_kinetic_energy_and_kirchhoff_momentum():
    """
    No gravity, damping or load: T = ½νᵀMν and the world-frame impulses are constant.

    With h = Mν, the linear impulse P = R h₁ and the angular impulse about the world
    origin L = R h₂ + p × P are conserved (Kirchhoff); all to 1e-9 relative over 10 s at
    1 kHz for a tumbling body with coupled added mass.
    """
    mdl = _model()
    nu0 = np.array([1.0, 0.3, -0.2, 2.5, 0.8, -1.3])
    p, q, nu = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), nu0.copy()

    def invariants(p, q, nu):
        h = mdl.M @ nu
        R = rotation_matrix(q)
        P = R @ h[:3]
        return kinetic_energy(mdl, nu), P, R @ h[3:] + np.cross(p, P)

    e0, P0, L0 = invariants(p, q, nu)
    for _ in range(10_000):
        p, q, nu = rkmk4_step(mdl, p, q, nu, np.zeros(6), 1e-3)
    e1, P1, L1 = invariants(p, q, nu)
    assert abs(e1 - e0) <= 1e-9 * e0
    assert np.linalg.norm(P1 - P0) <= 1e-9 * np.linalg.norm(P0)
    assert np.linalg.norm(L1 - L0) <= 1e-9 * np.linalg.norm(L0)


def test_roll_spin_up_closed_form_up_to_two_rad_per_step(basis):
    """
    1e5 N m of roll on the paper body (roll inertia 3.93 kg m², no roll added mass) for 80 ms.

    The roll rate reaches τt/I ≈ 2,036 rad/s (2 rad per 1 ms step); the roll equation is
    decoupled, so p = τt/I and the roll angle φ = τt²/(2I) are closed forms, and the
    exponential-map update is exact for a rate linear in time (Simpson's weights, parallel
    stage rates, no commutator). No gravity (its pitch moment would tilt the axis). Compiled
    path.
    """
    st = Stepper(basis, validate({'max_force_n': 1e5, 'max_torque_nm': 1e5,
                                  'gravity_mps2': 0.0}))
    assert st.compiled is not None
    I_roll = st.rigid.M[3, 3]
    assert np.all(st.rigid.M[3, :3] == 0.0) and np.all(st.rigid.M[3, 4:] == 0.0)
    tau, t = 1e5, 0.08
    s = st.advance(st.initial_state(), np.array([0.0, 0.0, 0.0, tau, 0.0, 0.0]), 80)
    assert s.nu[3] == pytest.approx(tau * t / I_roll, rel=1e-9)
    phi = 0.5 * tau * t * t / I_roll
    expect = np.array([math.sin(phi / 2), 0.0, 0.0, math.cos(phi / 2)])
    sign = np.sign(s.q @ expect)
    np.testing.assert_allclose(sign * s.q, expect, atol=1e-12)
    assert abs(float(s.q @ s.q) - 1.0) <= 1e-14


@pytest.mark.parametrize('torque, seconds', [(1e5, 3.0), (1e3, 20.0)])
def test_issue_roll_torque_spin_up_does_not_raise(basis, torque, seconds):
    """
    The replay failure of issue 7, through the Runner, collecting outputs: no exception.

    The body spins up without bound (no damping). Once |ω| dt passes the explicit stability
    bound of the 4th-order stages (≈ 2.8, at ~2,800 rad/s at 1 kHz, reached after 0.11 s
    and 11 s here), the gyroscopic coupling of the velocity equations diverges: the step
    then returns non-finite values and the Runner's reset policy takes over; nothing raises.
    Up to there every output attitude is a unit quaternion.
    """
    cfg = validate({'max_force_n': 1e5, 'max_torque_nm': 1e5, 'command_timeout_s': 3600.0})
    st = Stepper(basis, cfg)
    r = Runner(st)
    r.submit('base_link', [0.0, 0.0, 0.0, torque, 0.0, 0.0], r.t_of(0))
    n = int(round(seconds * cfg.integration_rate_hz))
    seen = []
    with np.errstate(all='ignore'):
        r.advance_to(n, lambda k, t, o: seen.append((o.q.copy(), o.nu[3])))
    assert r.state.step == n
    q = np.array([x[0] for x in seen])
    rate = np.array([x[1] for x in seen])
    finite = np.all(np.isfinite(q), axis=1)
    assert finite[0] and np.nanmax(np.abs(rate)) > 2000.0        # it did spin up
    np.testing.assert_allclose(np.sum(q[finite] ** 2, axis=1), 1.0, atol=1e-14)
    # and then diverged: the Runner's policy reset it to the initial state, finite again
    assert r.nonfinite_resets == 1 and np.all(np.isfinite(r.state.nu))


def test_roll_spin_up_python_and_compiled_agree(basis):
    """0.3 s of the 1e5 N m roll torque, through the divergence: both paths agree."""
    st = Stepper(basis, validate({'max_force_n': 1e5, 'max_torque_nm': 1e5}))
    w = np.array([0.0, 0.0, 0.0, 1e5, 0.0, 0.0])
    with np.errstate(all='ignore'):
        a = st.advance(st.initial_state(), w, 100)
        b = st.initial_state()
        for _ in range(100):
            b = st.step(b, w)
        assert abs(b.nu[3]) > 2000.0
        for f in FIELDS:                                    # bit for bit while finite
            assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), f
        a = st.advance(a, w, 200)
        for _ in range(200):
            b = st.step(b, w)
    assert not np.all(np.isfinite(b.nu))
    for f in FIELDS:                                        # the same non-finite pattern
        np.testing.assert_array_equal(np.isnan(getattr(a, f)), np.isnan(getattr(b, f)))


@pytest.mark.parametrize('nu3', [1e300, math.inf, math.nan])
def test_diverged_rate_gives_non_finite_values_not_an_exception(basis, nu3):
    """A roll rate that overflows in the step: non-finite state on both paths, no raise."""
    st = Stepper(basis, validate({}))
    s0 = st.initial_state()
    s = State(step=0, p=s0.p.copy(), q=s0.q.copy(), nu=np.array([0, 0, 0, nu3, 0, 0.0]),
              eta=s0.eta.copy(), eta_dot=s0.eta_dot.copy())
    w = np.zeros(6)
    with np.errstate(all='ignore'):
        a = st.advance(s, w, 3)
        b = s
        for _ in range(3):
            b = st.step(b, w)
    for x in (a, b):
        assert x.step == 3
        assert not np.all(np.isfinite(x.q))
    for f in FIELDS:
        np.testing.assert_array_equal(np.isnan(getattr(a, f)), np.isnan(getattr(b, f)))


def test_zero_quaternion_gives_nan_not_an_exception():
    mdl = _model()
    p, q, nu = rkmk4_step(mdl, np.zeros(3), np.zeros(4), np.ones(6), np.zeros(6), 1e-3)
    assert np.all(np.isnan(p)) and np.all(np.isnan(q)) and np.all(np.isnan(nu))

"""
The one numpy implementation of the vehicle loads (core/loads/vehicle_loads.py) and its C copy.

The compiled stepper's ``hydro_loads`` (core/dynamics/_blockstep.c) evaluates the same formulas in
the same order, so on random states (reverse flow and angles of attack beyond the fins' stall
included) and random wrenches it must agree bit for bit: the load-point forces of
:meth:`.VehicleLoads.point_forces` against ``BlockStepper.point_forces``, and one step of
the Python stepper (the numpy loads at every RKMK4 stage) against one compiled step. The
sums are checked against r × f formed independently, and the water-exit stepper's matrices
against the functions they are derived from.
"""
from __future__ import annotations

import dataclasses

from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.state import State
from hydroelastic_ros.core.dynamics.stepper import quaternion_from_rpy, Stepper
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import default_basis_path
import numpy as np
import pytest

FIELDS = ('p', 'q', 'nu', 'eta', 'eta_dot')
CURRENT = (0.4, -0.3, 0.1)


@pytest.fixture(scope='module')
def stepper():
    """Return the default vehicle (66 strips, hull lift, 4 tail fins), compiled, a current."""
    st = Stepper(load_basis(default_basis_path()),
                 validate({'current_velocity': list(CURRENT)}))
    assert st.compiled is not None and st.compiled.has_point_forces
    assert st.loads.n_fins == 4 and st.loads.kh > 0
    return st


def random_states(st, n: int, seed: int):
    """
    Return n states: any attitude, a few m/s either way along the axis, rates, modal velocities.

    Half of them with a small cross flow (the fins below their stall angle), half with a
    large one (stalled fins).
    """
    rng = np.random.default_rng(seed)
    q = np.array([quaternion_from_rpy(*rng.uniform(-np.pi, np.pi, 3)) for _ in range(n)])
    cross = np.where(np.arange(n) % 2 == 0, 0.1, 2.0)[:, None]
    nu = np.column_stack([rng.normal(0, 3.0, n), rng.normal(0, 1.0, (n, 2)) * cross,
                          rng.normal(0, 0.3, (n, 3)) * cross])
    eta = rng.normal(0, 1e-4, (n, st.n_modes))
    eta_dot = rng.normal(0, 0.05, (n, st.n_modes))
    return q, nu, eta, eta_dot


def fin_angles(L, V):
    """Return the fins' |angle of attack| (rad) of relative velocities V, formed here."""
    j = 3 * L.m + 3
    _, ny, nz = L.fin_table[:3]
    fux = V[:, j::3]
    wf = V[:, j + 1::3] * ny + V[:, j + 2::3] * nz
    return np.abs(np.arctan2(wf, np.abs(fux)))


def test_point_forces_of_random_states_are_the_c_kernel_bit_for_bit(stepper):
    st, L = stepper, stepper.loads
    q, nu, _, eta_dot = random_states(st, 200, seed=5)
    ref = L.point_forces(q, nu, L.elastic_velocity(eta_dot), CURRENT)
    got = st.compiled.point_forces(q, nu, eta_dot, CURRENT)
    assert got.shape == ref.shape == (200, L.n_rows)
    assert np.all(np.isfinite(ref)) and np.max(np.abs(ref)) > 100.0
    assert got.tobytes() == ref.tobytes()
    # the random states cover stalled fins, unstalled ones and reverse flow
    alpha = fin_angles(L, L.relative_velocity(q, nu, L.elastic_velocity(eta_dot), CURRENT))
    stall = L.fin_table[5]
    assert np.any(alpha > stall) and np.any(alpha < stall)
    assert np.any(nu[:, 0] < 0) and np.any(nu[:, 0] > 0)
    # a row alone gives the bits it gives among many
    for i in (0, 77, 199):
        one = L.point_forces(q[i], nu[i], L.elastic_velocity(eta_dot[i]), CURRENT)
        assert one.tobytes() == ref[i:i + 1].tobytes()


def test_a_step_from_random_states_with_random_wrenches_is_the_c_kernel(stepper):
    """
    One Python step (numpy loads at each RKMK4 stage, ψᵀf of the first) equals one C step.

    Bit for bit in every state field, so the stage resultants and the generalized force of
    the loads are summed as the C sums them.
    """
    st = stepper
    q, nu, eta, eta_dot = random_states(st, 40, seed=9)
    W = np.random.default_rng(10).normal(0, 300.0, (40, 6))
    for i in range(40):
        s = State(step=0, p=np.array([1.0, -2.0, -5.0]), q=q[i], nu=nu[i], eta=eta[i],
                  eta_dot=eta_dot[i])
        a = st.advance(s, W[i], 1)
        b = st.step(s, W[i])
        for f in FIELDS:
            assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), (i, f)
        assert not np.array_equal(b.nu, nu[i])


def test_resultants_are_the_forces_and_their_moments_about_the_origin(stepper):
    """Σ f and Σ r × f at r = (x, 0, z_a), formed independently, per term and in total."""
    st, L = stepper, stepper.loads
    q, nu, _, eta_dot = random_states(st, 20, seed=21)
    f = L.point_forces(q, nu, L.elastic_velocity(eta_dot), CURRENT)
    m = L.m
    # every load row as (point, direction)
    point = np.concatenate([np.tile(np.arange(m), 3), np.repeat(m + np.arange(1 + L.n_fins), 3)])
    axis = np.concatenate([np.repeat([0, 1, 2], m), np.tile([0, 1, 2], 1 + L.n_fins)])
    r = np.column_stack([L.point_x[point], np.zeros(point.size), np.full(point.size, L.za)])
    F = np.zeros((f.shape[0], point.size, 3))
    F[:, np.arange(point.size), axis] = f
    M = np.cross(r[None], F)
    T = L.resultants(f)
    groups = {0: np.arange(m), 1: np.arange(m, 3 * m), 2: 3 * m + np.arange(3),
              3: 3 * m + 3 + np.arange(3 * L.n_fins)}
    for term, rows in groups.items():
        want = np.concatenate([F[:, rows].sum(axis=1), M[:, rows].sum(axis=1)], axis=1)
        scale = np.max(np.abs(want))
        assert scale > 0
        assert np.max(np.abs(T[:, term] - want)) <= 1e-12 * scale, term
    assert np.all(f[:, 3 * m] == 0.0)                   # hull lift: no axial force
    total = L.resultant(f)
    assert np.array_equal(total, ((T[:, 0] + T[:, 1]) + T[:, 2]) + T[:, 3])
    _, tau = L.wrench(q, nu, L.elastic_velocity(eta_dot), CURRENT)
    assert np.array_equal(tau, total)


def test_load_terms_are_the_resultants_and_an_empty_body_has_none(stepper):
    st, L = stepper, stepper.loads
    q, nu, eta, eta_dot = random_states(st, 1, seed=2)
    s = State(step=0, p=np.zeros(3), q=q[0], nu=nu[0], eta=eta[0], eta_dot=eta_dot[0])
    terms = st.load_terms(s, np.zeros(6))
    T = L.resultants(L.point_forces(q, nu, L.elastic_velocity(eta_dot), CURRENT))[0]
    for i, name in enumerate(('drag', 'cross_flow', 'hull_lift', 'fins')):
        assert np.array_equal(terms[name], T[i]), name
    # at rest in still water every load vanishes
    still = dataclasses.replace(st.config, current_velocity=(0.0, 0.0, 0.0))
    f0 = L.point_forces(np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(6), np.zeros(L.n_rows),
                        still.current_velocity)
    assert np.all(f0 == 0.0)


def test_force_slopes_are_the_derivatives_they_claim(stepper):
    """Axial drag and each normal component's own direction: central differences, 1e-6."""
    st, L = stepper, stepper.loads
    q, nu, _, eta_dot = random_states(st, 3, seed=4)
    V = L.relative_velocity(q, nu, L.elastic_velocity(eta_dot), CURRENT)
    D = L.force_slopes(V)
    m = L.m
    h = 1e-6
    for r in list(range(0, 3 * m, 7)) + [3 * m + 1, 3 * m + 2]:
        Vp, Vm = V.copy(), V.copy()
        Vp[:, r] += h
        Vm[:, r] -= h
        fd = (L.forces_of_velocity(Vp)[:, r] - L.forces_of_velocity(Vm)[:, r]) / (2 * h)
        assert D[:, r] == pytest.approx(fd, rel=1e-6, abs=1e-9), r
    assert np.all(D[:, 3 * m + 3:] == 0.0)            # the fins: left out


def test_wetted_share_of_strips_and_points(stepper):
    L = stepper.loads
    m = L.m
    x0, x1 = float(L.strip_lo[0]), float(L.strip_lo[-1] + 1.0 / L.strip_inv[-1])
    assert np.all(L.wetted_share(x1 + 1.0) == 1.0)
    assert np.all(L.wetted_share(x0 - 1.0) == 0.0)
    i = m // 2
    w = L.wetted_share(float(L.strip_x[i]))
    assert w[i] == pytest.approx(0.5, abs=1e-12)
    assert np.all(w[:i] == 1.0) and np.all(w[i + 1:m] == 0.0)
    assert np.array_equal(w[m:], (L.point_x[m:] <= L.strip_x[i]).astype(float))
    # a dry point carries no force, a wet share scales a strip's force
    q = np.array([[0.0, 0.0, 0.0, 1.0]])
    nu = np.array([[1.0, 0.5, -0.3, 0.0, 0.2, 0.1]])
    e = np.zeros((1, L.n_rows))
    full = L.point_forces(q, nu, e, (0.0, 0.0, 0.0))[0]
    half = L.point_forces(q, nu, e, (0.0, 0.0, 0.0), wet=w)[0]
    for c in range(3):
        assert half[c * m + i] == pytest.approx(0.5 * full[c * m + i], rel=1e-15)
        assert np.all(half[c * m + i + 1:(c + 1) * m] == 0.0)
        assert np.array_equal(half[c * m:c * m + i], full[c * m:c * m + i])

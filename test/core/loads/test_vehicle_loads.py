"""Manoeuvring loads on the strips (core/loads/vehicle_loads.py) against closed forms."""
from __future__ import annotations

import copy
import dataclasses
import math

from hydroelastic_ros.core.dynamics import fast
from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.rigid import kinetic_energy, munk_moment
from hydroelastic_ros.core.dynamics.state import State
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.core.loads.hydrodynamics import Fin, HullHydrodynamics
from hydroelastic_ros.core.modal.beam import interpolate, point_load_matrix
from hydroelastic_ros.core.modal.dofs import rigid_shapes
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import CASE_A, shipped
import numpy as np
import pytest

RHO = 1000.0


@pytest.fixture(scope='module')
def basis():
    # the bare hull: the potential-flow model without the shipped viscous loads
    return dataclasses.replace(load_basis(shipped(CASE_A)), hydrodynamics=None)


def with_hydro(basis, hydro, r_g=None):
    """Return a copy of ``basis`` carrying ``hydrodynamics`` (and a centre of gravity)."""
    b = copy.copy(basis)
    object.__setattr__(b, 'hydrodynamics', hydro)
    if r_g is not None:
        object.__setattr__(b, 'centre_of_gravity_m', np.asarray(r_g, dtype=float))
    return b


def cylinder(basis, *, D=0.5, cdc=1.1, cd=0.3, area=None, fins=(), lift=0.0, lift_x=0.0,
             n=None):
    """Build the strips of a uniform cylinder of diameter D over the beam length."""
    x = np.asarray(basis.nodes_x, dtype=float)
    edges = x if n is None else np.linspace(x[0], x[-1], n + 1)
    mid, ell = 0.5 * (edges[1:] + edges[:-1]), np.diff(edges)
    return HullHydrodynamics(
        density_kg_m3=RHO, axial_cd=cd, axial_area_m2=np.pi * D * D / 4 if area is None else area,
        strip_x_m=mid, strip_length_m=ell, strip_diameter_m=np.full(mid.size, D),
        strip_cdc=np.full(mid.size, cdc), hull_lift_coefficient=lift,
        hull_lift_area_m2=0.3 if lift else 0.0, hull_lift_x_m=lift_x, fins=tuple(fins))


def tail_fins(x_f, area=0.2, slope=3.0):
    return tuple(Fin(f'f{i}', x_f, roll, area, slope, 20.0, 0.5, cd0=0.01)
                 for i, roll in enumerate((0.0, 90.0, 180.0, 270.0)))


def make(basis, hydro, *, python=False, **params):
    params.setdefault('gravity_mps2', 0.0)
    params.setdefault('max_mode_frequency_hz', 0.0)
    params.setdefault('modal_damping_ratio', 0.0)
    params.setdefault('publish_rate_hz', params.get('integration_rate_hz', 1000.0))
    b = with_hydro(basis, hydro)
    if python:
        mp = pytest.MonkeyPatch()
        mp.setenv(fast.ENV_DISABLE, '1')
        try:
            return Stepper(b, validate(params))
        finally:
            mp.undo()
    return Stepper(b, validate(params))


def state(st, nu=None, q=(0.0, 0.0, 0.0, 1.0), eta_dot=None):
    k = st.n_modes
    return State(step=0, p=np.zeros(3), q=np.array(q, dtype=float),
                 nu=np.zeros(6) if nu is None else np.array(nu, dtype=float),
                 eta=np.zeros(k), eta_dot=np.zeros(k) if eta_dot is None else eta_dot)


def test_point_loads_have_the_exact_rigid_resultant(basis):
    """Tᵀ P(x) = [I; S(r)]: the resultant summed directly is the one of the nodal loads."""
    x = np.asarray(basis.nodes_x, dtype=float)
    T = rigid_shapes(x, 0.0)
    for xs in (x[0], 0.123, x[-1]):
        P = point_load_matrix(x, xs, basis.beam_model, basis.props)[:, :3]
        R = T.T @ P
        expect = np.vstack([np.eye(3), [[0, 0, 0], [0, 0, -xs], [0, xs, 0]]])
        assert np.max(np.abs(R - expect)) <= 1e-12 * max(1.0, abs(xs))


def test_broadside_cylinder_feels_the_cross_flow_drag(basis):
    """½ ρ C_dc D L v² within 0.5 %, statically and as the terminal drift speed."""
    D, cdc = 0.5, 1.1
    st = make(basis, cylinder(basis, D=D, cdc=cdc, cd=0.0), python=True)
    L = float(basis.nodes_x[-1] - basis.nodes_x[0])
    for v in (0.3, 2.0):
        t = st.load_terms(state(st, nu=[0, v, 0, 0, 0, 0]), np.zeros(6))
        want = 0.5 * RHO * cdc * D * L * v * v
        assert t['cross_flow'][1] == pytest.approx(-want, rel=5e-3)
        assert abs(t['cross_flow'][2]) < 1e-9 * want
    # drift under a steady lateral force at the strips' centre: v = √(2F / (ρ C_dc D L))
    st = make(basis, cylinder(basis, D=D, cdc=cdc, cd=0.0), modal_damping_ratio=0.05,
              integration_rate_hz=200.0)
    F, xc = 500.0, float(np.mean(st.loads.strip_x))
    w = np.array([0, 0, F, 0, -(xc - st.thrust_x) * F, 0])
    s = st.advance(st.initial_state(), w, 6000)           # 30 s, τ ≈ 1.7 s
    assert s.nu[2] == pytest.approx(math.sqrt(2 * F / (RHO * cdc * D * L)), rel=5e-3)


@pytest.mark.parametrize('T', [100.0, 1500.0])
def test_terminal_speed_under_thrust(basis, T):
    """√(2T / (ρ C_d A_ref)) within 0.5 % (cross flow on but symmetric, gravity off)."""
    cd, A = 0.3, 0.2
    st = make(basis, cylinder(basis, cd=cd, area=A), modal_damping_ratio=0.05,
              integration_rate_hz=200.0)
    s = st.advance(st.initial_state(), np.array([T, 0, 0, 0, 0, 0]), 24_000)   # 120 s
    assert s.nu[0] == pytest.approx(math.sqrt(2 * T / (RHO * cd * A)), rel=5e-3)
    assert np.max(np.abs(s.nu[1:])) < 1e-9


def test_remus_like_straight_run_from_x_uu(basis):
    """Axial coefficient converted from Prestero's X_uu = −1.62 kg/m: u = √(T/|X_uu|), 1 %."""
    x_uu, d = -1.62, 0.191                    # Prestero 2001, Table 4.3; hull diameter
    area = math.pi * d * d / 4
    cd = 2 * abs(x_uu) / (RHO * area)         # X_uu = −½ ρ C_d A_ref
    st = make(basis, cylinder(basis, D=d, cd=cd, area=area), modal_damping_ratio=0.05,
              integration_rate_hz=200.0)
    T = 200.0                                 # 11 m/s: the paper body is 20x REMUS's mass
    s = st.advance(st.initial_state(), np.array([T, 0, 0, 0, 0, 0]), 40_000)   # 200 s
    assert s.nu[0] == pytest.approx(math.sqrt(T / abs(x_uu)), rel=1e-2)


def test_current_pushes_a_body_at_rest_like_motion_through_still_water(basis):
    """A body at rest in a current U feels the loads of one moving at −U in still water."""
    hyd = cylinder(basis, fins=tail_fins(float(basis.nodes_x[1])), lift=0.5, lift_x=-0.4)
    U = np.array([0.7, -0.4, 0.3])
    q = np.array([0.1, -0.2, 0.3, 0.9])
    q /= np.linalg.norm(q)
    st_c = make(basis, hyd, python=True, current_velocity=U.tolist())
    st_0 = make(basis, hyd, python=True)
    from hydroelastic_ros.core.dynamics.stepper import rotation_matrix
    ub = rotation_matrix(q).T @ U
    a = st_c.load_terms(state(st_c, q=q), np.zeros(6))
    b = st_0.load_terms(state(st_0, nu=np.concatenate([-ub, np.zeros(3)]), q=q), np.zeros(6))
    for term in ('drag', 'cross_flow', 'hull_lift', 'fins'):
        assert np.allclose(a[term], b[term], rtol=1e-12, atol=1e-12), term
    assert np.linalg.norm(a['cross_flow']) > 1.0 and np.linalg.norm(a['fins']) > 0.1
    # and it is pushed downstream: accelerates along U
    s = st_c.advance(state(st_c, q=q), np.zeros(6), 200)
    assert float(rotation_matrix(s.q) @ s.nu[:3] @ U) > 0


@pytest.mark.parametrize('axis', ['pitch', 'yaw'])
def test_passive_fins_make_the_hull_statically_stable(basis, axis):
    """
    Check the sign of the moment at a small angle of attack.

    The fins restore; the bare hull's Munk moment does not.
    """
    x_f = float(basis.nodes_x[1])
    U, alpha = 2.0, math.radians(2.0)
    comp, idx, stable_sign = ((2, 4, -1.0) if axis == 'pitch' else (1, 5, +1.0))
    # a positive w turns the nose up (stable: M_y < 0); a positive v turns it to port (N > 0)
    for fins, expect_stable in ((tail_fins(x_f), True), ((), False)):
        st = make(basis, cylinder(basis, fins=fins, lift=0.3, lift_x=-0.6), python=True)
        nu = np.zeros(6)
        nu[0], nu[comp] = U * math.cos(alpha), U * math.sin(alpha)
        t = st.load_terms(state(st, nu=nu), np.zeros(6))
        moment = sum(t[k][idx] for k in ('cross_flow', 'hull_lift', 'fins', 'drag')) \
            + munk_moment(st.rigid, nu)[idx - 3]
        assert (moment * stable_sign > 0) == expect_stable, (axis, fins != (), moment)


def test_mode_one_damping_from_a_steady_cross_flow(basis):
    """Free decay of bend_z_1 in a steady broadside flow U: ζ within 5 % of strip theory."""
    D, cdc, U = 0.5, 1.1, 2.0
    hyd = cylinder(basis, D=D, cdc=cdc, cd=0.0)
    st = make(basis, hyd, max_modes=3, integration_rate_hz=4000.0)
    L = st.loads
    k1 = int(np.argmin(st.omega))
    # steady heave at U, held by a force at the strips' centre equal to the drag
    F = 0.5 * RHO * cdc * D * float(np.sum(hyd.strip_length_m)) * U * U
    xc = float(np.mean(L.strip_x))
    w = np.array([0, 0, F, 0, -(xc - st.thrust_x) * F, 0])
    ew = L.rows[2 * L.m:3 * L.m, k1]                              # ψ_w(x_i)
    m_gen = float(st.psi[:, k1] @ (basis.mass_matrix + basis.added_mass_matrix) @ st.psi[:, k1])
    c = RHO * cdc * D * U * hyd.strip_length_m                    # d(½ρC D|v|v)/dv · ℓ
    zeta_pred = float(np.sum(c * ew ** 2)) / (2 * st.omega[k1] * m_gen)
    ed = np.zeros(st.n_modes)
    ed[k1] = 0.01 * U / np.max(np.abs(ew))                        # elastic velocity ≪ U
    s = state(st, nu=[0, 0, U, 0, 0, 0], eta_dot=ed)
    n, sig = 8000, []
    for _ in range(n):
        s = st.step(s, w)
        sig.append(s.eta[k1])
    sig = np.array(sig)
    # peak-to-trough amplitudes (parabolic peak interpolation), log-linear fit
    d = np.diff(sig)
    ext = np.nonzero(np.sign(d[1:]) != np.sign(d[:-1]))[0] + 1
    vals = []
    for i in ext:
        y0, y1, y2 = sig[i - 1], sig[i], sig[i + 1]
        den = y0 - 2 * y1 + y2
        off = 0.5 * (y0 - y2) / den if den != 0 else 0.0
        vals.append((i + off, y1 - 0.25 * (y0 - y2) * off))
    t = np.array([v[0] for v in vals]) * st.dt
    y = np.array([v[1] for v in vals])
    amp = np.abs(np.diff(y))
    tm = 0.5 * (t[1:] + t[:-1])
    slope = np.polyfit(tm, np.log(amp), 1)[0]
    wd = np.pi / np.mean(np.diff(t))
    zeta = -slope / math.hypot(wd, slope)
    assert zeta_pred > 1e-3
    assert zeta == pytest.approx(zeta_pred, rel=0.05), (zeta, zeta_pred)


def test_energy_conserved_with_every_viscous_term_off(basis):
    """All coefficients 0: kinetic energy conserved as without hydrodynamics."""
    hyd = cylinder(basis, cdc=0.0, cd=0.0)
    st = make(basis, hyd)
    s = state(st, nu=[1.0, 0.3, -0.2, 0.5, 0.4, -0.3])
    e0 = kinetic_energy(st.rigid, s.nu)
    s = st.advance(s, np.zeros(6), 5000)
    assert abs(kinetic_energy(st.rigid, s.nu) - e0) <= 1e-9 * e0


def test_drag_dissipates_and_elastic_velocity_enters_the_relative_flow(basis):
    hyd = cylinder(basis)
    st = make(basis, hyd, python=True)
    s = state(st, nu=[1.0, 0.3, -0.2, 0.1, 0.4, -0.3])
    e0 = kinetic_energy(st.rigid, s.nu)
    s = st.advance(s, np.zeros(6), 200)
    assert kinetic_energy(st.rigid, s.nu) < e0
    # a pure elastic velocity gives a cross-flow force equal to ψ_w(x_i) η̇ broadside
    ed = np.zeros(st.n_modes)
    ed[0] = 3.0
    t = st.load_terms(state(st, eta_dot=ed), np.zeros(6))
    f = interpolate(np.asarray(basis.nodes_x), st.loads.strip_x, basis.beam_model,
                    basis.props)['w'] @ st.psi @ ed
    want = -np.sum(st.loads.kc * np.abs(f) * f)
    assert t['cross_flow'][2] == pytest.approx(want, rel=1e-12)


def test_hydrodynamics_none_is_the_stepper_of_today(basis):
    """No hydrodynamics attribute and hydrodynamics None give the same bits."""
    params = validate({'gravity_mps2': 9.80665, 'initial_rpy_deg': [3.0, -8.0, 20.0]})
    a = Stepper(basis, params)
    b = Stepper(with_hydro(basis, None), params)
    assert a.loads is None and b.loads is None
    w = np.array([800.0, 30.0, -20.0, 1.0, 5.0, -4.0])
    sa = a.advance(a.initial_state(), w, 500)
    sb = b.advance(b.initial_state(), w, 500)
    for f in ('p', 'q', 'nu', 'eta', 'eta_dot'):
        assert getattr(sa, f).tobytes() == getattr(sb, f).tobytes()


def test_load_terms_gravity_and_buoyancy(basis):
    st = make(basis, cylinder(basis), gravity_mps2=9.80665, python=True)
    t = st.load_terms(state(st), np.array([10.0, 0, 0, 0, 0, 0]))
    assert t['gravity'][2] == pytest.approx(-basis.mass_kg * 9.80665)
    assert t['buoyancy'][2] == pytest.approx(basis.displaced_mass_kg * 9.80665)
    assert t['command'][0] == 10.0
    assert set(t) == {'buoyancy', 'gravity', 'drag', 'cross_flow', 'hull_lift', 'fins',
                      'command'}


def test_fin_outside_the_body_is_refused(basis):
    hyd = cylinder(basis, fins=(Fin('far', 50.0, 0.0, 0.1, 3.0, 20.0, 0.3),))
    with pytest.raises(ValueError, match='fin far'):
        make(basis, hyd)


def test_row_spans_cover_every_non_zero_entry(basis):
    """The compiled stepper sums each load-point row over [lo, hi) only: nothing is lost."""
    st = make(basis, cylinder(basis, fins=tail_fins(float(basis.nodes_x[2]))))
    L = st.loads
    lo, hi = L.row_span[:, 0], L.row_span[:, 1]
    cols = np.arange(L.k)
    outside = (cols[None, :] < lo[:, None]) | (cols[None, :] >= hi[:, None])
    assert not (L.rows[outside] != 0.0).any()
    assert ((hi - lo) < L.k).any()       # planar modes: the spans do skip zeros here
    rows_nz = L.rows != 0.0
    first = np.argmax(rows_nz, axis=1)
    assert np.array_equal(lo[rows_nz.any(axis=1)], first[rows_nz.any(axis=1)])

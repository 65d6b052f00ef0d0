"""
Water exit and entry on a basis family (core/exit/exit_stepper.py, immersion.py; issue 11).

Closed forms and tolerances (doc/exit.md §5): out of the water the rigid acceleration is −g
(0.1 %) and the modes ring at the dry frequencies (1 %); with s held at 1 the stepper is
today's :class:`Stepper` on the family's fully wetted end (1e-9); with viscous terms and
gravity off the energy ½vᵀ(M + A)v + ½ηᵀKη is conserved at constant s, under ``lagrange``
while s varies, and under ``momentum`` falls by the model's ½vᵀȦv, each within the scheme's
second order (measured slope); a free axial crossing keeps (M + A)v (momentum) or
(M + A)v² (lagrange) constant; at constant velocity the rate force is −Ȧv, or −½Ȧv for a
single coordinate under ``lagrange`` (1 %).
"""
from __future__ import annotations

from dataclasses import replace

from hydroelastic_ros.core.dynamics.config import RunConfig
from hydroelastic_ros.core.dynamics.state import State
from hydroelastic_ros.core.dynamics.stepper import quaternion_from_rpy, rotation_matrix, Stepper
from hydroelastic_ros.core.exit.exit_stepper import ExitStepper
from hydroelastic_ros.core.exit.immersion import PchipTable, wetted_fraction
import numpy as np
import pytest

G = 9.80665
UP = (0.0, -90.0, 0.0)          # nose up (REP-103 pitch is nose down positive)


def make(fam, *, velocity=(0.0,) * 6, force_model='lagrange', viscous=True,
         exact_ends=True, **cfg):
    return ExitStepper(fam, RunConfig(**cfg), force_model=force_model, viscous=viscous,
                       initial_velocity=velocity, exact_ends=exact_ends)


def total_energy(ex, st):
    e = ex.energy(st)
    return e['body_kinetic'] + e['fluid_kinetic'] + e['strain']


def world_vz(st):
    return float((rotation_matrix(st.q) @ st.nu[:3])[2])


# ---------------------------------------------------------------- immersion
def test_wetted_fraction_of_a_pose():
    xt, xn = -1.3, 2.0
    L = xn - xt
    for pitch_deg in (-90.0, -60.0, -30.0):
        R = rotation_matrix(quaternion_from_rpy(0.0, np.radians(pitch_deg), 0.0))
        c = R[2, 0]
        for s_true in (0.1, 0.5, 0.9):
            # put the axis point x_t + s L at z = 0
            p = np.array([0.0, 0.0, -(xt + s_true * L) * c])
            imm = wetted_fraction(p, R, x_tail=xt, x_nose=xn, z_surface=0.0, r_max=0.25)
            assert imm.s == pytest.approx(s_true, abs=1e-12)
            assert imm.x_waterline == pytest.approx(xt + s_true * L, abs=1e-12)
            assert not imm.nose_first
            # the oblique band r cot(α) / L, 0 when vertical
            alpha = np.radians(-pitch_deg)
            assert imm.oblique_band == pytest.approx(0.25 / np.tan(alpha) / L, abs=1e-12)
            # ds/dt = gradient · ν, against a finite difference along a body velocity
            nu = np.array([1.0, 0.3, -0.4, 0.2, 0.5, -0.3])
            h = 1e-5

            def moved(sign):
                w = sign * h * nu[3:]
                ang = np.linalg.norm(w)
                K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / ang
                dR = np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * K @ K
                # a body-frame velocity held for time ±h (exact for the rotation, and the
                # translation taken along the mid attitude: second order)
                Rm = R @ (np.eye(3) + 0.5 * (dR - np.eye(3)))
                return wetted_fraction(p + sign * h * Rm @ nu[:3], R @ dR, x_tail=xt,
                                       x_nose=xn, z_surface=0.0, r_max=0.25).s
            fd = (moved(1.0) - moved(-1.0)) / (2 * h)
            assert imm.gradient @ nu == pytest.approx(fd, rel=1e-7)
    R = rotation_matrix(quaternion_from_rpy(0.0, np.radians(60.0), 0.0))      # nose down
    imm = wetted_fraction(np.zeros(3), R, x_tail=xt, x_nose=xn, z_surface=0.0, r_max=0.25)
    assert imm.nose_first and imm.s == pytest.approx(xn / L)
    R = np.eye(3)                                                           # horizontal
    for z, s in ((-1.0, 1.0), (1.0, 0.0)):
        imm = wetted_fraction(np.array([0, 0, z]), R, x_tail=xt, x_nose=xn, z_surface=0.0,
                              r_max=0.25)
        assert imm.s == s and imm.clamped and imm.oblique_band == np.inf


def test_pchip_table_is_c1_exact_and_bounded():
    s = np.array([0.0, 0.01, 0.1, 0.3, 0.6, 0.95, 1.0])
    vals = np.stack([np.array([0.0, 24.0, 32.0, 32.3, 32.2, 35.0, 54.0]),
                     s ** 2 * 3.0], axis=1)
    tab = PchipTable(s, vals)
    for i, si in enumerate(s):
        assert np.allclose(tab.eval(si)[0], vals[i], rtol=0, atol=1e-12)
    for si in s[1:-1]:                         # the derivative is continuous at the knots
        left, right = tab.eval(si - 1e-10)[1], tab.eval(si + 1e-10)[1]
        assert np.allclose(left, right, rtol=1e-6, atol=1e-6)
    grid = np.linspace(0, 1, 2001)
    v = np.array([tab.eval(g)[0] for g in grid])
    for j in range(2):                         # no overshoot: within each interval's samples
        idx = np.clip(np.searchsorted(s, grid, side='right') - 1, 0, s.size - 2)
        lo = np.minimum(vals[idx, j], vals[idx + 1, j]) - 1e-12
        hi = np.maximum(vals[idx, j], vals[idx + 1, j]) + 1e-12
        assert np.all((v[:, j] >= lo) & (v[:, j] <= hi))
    g0 = 0.4
    d = tab.eval(g0)[1]
    fd = (tab.eval(g0 + 1e-7)[0] - tab.eval(g0 - 1e-7)[0]) / 2e-7
    assert np.allclose(d, fd, rtol=1e-6)


# ---------------------------------------------------------------- out of the water
@pytest.mark.parametrize('exact_ends', [True, False])
def test_out_of_water_falls_at_g(paper_family, exact_ends):
    ex = make(paper_family, velocity=(3.0, 0, 0, 0, 0, 0), initial_position=(0, 0, 50.0),
              initial_rpy_deg=UP, exact_ends=exact_ends)
    st0 = ex.initial_state()
    assert ex.immersion(st0.p, st0.q).s == 0.0
    st = ex.advance(st0, np.zeros(6), 200)
    assert ex.last_path == ('dry' if exact_ends else 'midpoint')
    a = (world_vz(st) - world_vz(st0)) / (200 * ex.dt)
    assert a == pytest.approx(-G, rel=1e-3)
    assert abs(a + G) < 1e-9 * G               # measured: exact to round-off
    assert np.max(np.abs(st.eta)) < 1e-12       # uniform gravity does not bend a free body


def _peak_hz(x, dt):
    x = (x - x.mean()) * np.hanning(x.size)
    n = 16 * x.size
    spec = np.abs(np.fft.rfft(x, n))
    k = int(np.argmax(spec))
    a, b, c = spec[k - 1], spec[k], spec[k + 1]
    k = k + 0.5 * (a - c) / (a - 2 * b + c)
    return k / (n * dt)


@pytest.mark.parametrize('exact_ends', [True, False])
def test_out_of_water_rings_at_the_dry_frequency(paper_family, exact_ends):
    ex = make(paper_family, initial_position=(0, 0, 50.0), initial_rpy_deg=UP,
              modal_damping_ratio=0.0, exact_ends=exact_ends)
    st = ex.initial_state()
    i1 = ex.mode_names.index('bend_z_1')
    eta = np.zeros(ex.n_modes)
    eta[i1] = 1e-3
    eta[ex.mode_names.index('bend_z_2')] = 4e-4
    st = replace(st, eta=eta)
    tip = []
    for _ in range(2048):
        st = ex.step(st, np.zeros(6))
        tip.append(ex.outputs(st, np.zeros(6)).tip_deflection[2])
    f = _peak_hz(np.array(tip), ex.dt)
    fd = float(paper_family.dry_freq_hz[0])
    assert paper_family.coordinate_names[6] == 'bend_z_1'
    assert f == pytest.approx(fd, rel=1e-2)
    if exact_ends:
        assert f == pytest.approx(fd, rel=1e-3)            # measured 2e-5 (exact ZOH)
    else:                                                  # implicit midpoint's own frequency
        w = 2 * np.pi * fd
        assert f == pytest.approx(2 / ex.dt * np.arctan(w * ex.dt / 2) / (2 * np.pi), rel=1e-3)


# ---------------------------------------------------------------- fully wetted, s held
def test_fully_wetted_is_todays_stepper(paper_family):
    cfg = dict(initial_position=(0, 0, -50.0), initial_rpy_deg=(0, 10, 0))
    ex = make(paper_family, velocity=(2.0, 0, 0.3, 0, 0.05, 0), **cfg)
    end = ex.ends[1]
    today = Stepper(end.basis, replace(RunConfig(**cfg), max_modes=0,
                                       max_mode_frequency_hz=0.0))
    w = np.array([400.0, 0.0, 60.0, 0.0, 20.0, 5.0])
    st = ex.initial_state()
    ws = end.to_end(st)
    for _ in range(10):
        st = ex.advance(st, w, 40)
        ws = today.advance(ws, w, 40)
        back = end.from_end(ws)
        assert ex.last_path == 'wet'
        for k in ('p', 'q', 'nu', 'eta', 'eta_dot'):
            a, b = getattr(st, k), getattr(back, k)
            assert np.max(np.abs(a - b)) <= 1e-9 * (1 + np.max(np.abs(b))), k
    # the change of coordinates is exact both ways (round-off)
    rng = np.random.default_rng(3)
    s0 = State(step=5, p=rng.normal(size=3), q=quaternion_from_rpy(0.3, -0.2, 1.0),
               nu=rng.normal(size=6), eta=rng.normal(size=ex.n_modes) * 1e-3,
               eta_dot=rng.normal(size=ex.n_modes) * 1e-2)
    s1 = end.from_end(end.to_end(s0))
    for k in ('p', 'q', 'nu', 'eta', 'eta_dot'):
        assert np.allclose(getattr(s1, k), getattr(s0, k), rtol=0, atol=1e-13), k
    # its modes are the family's fully wetted ones: exactly on all the family's coordinates,
    # and above them (Rayleigh–Ritz) on the retained ones (measured +0.6 % bend 1, +2.2 %
    # bend 2 with the default 120 Hz cut of the dry coordinates)
    f1 = dict(zip(paper_family.wet_names, paper_family.wet_freq_hz[-1]))
    full = make(paper_family, max_mode_frequency_hz=0.0).ends[1].basis
    lowest = np.sort(paper_family.wet_freq_hz[-1])[:10]
    assert np.allclose(np.sort(full.wet_freq_hz)[:10], lowest, rtol=1e-9, atol=0)
    for name, fh in zip(end.basis.wet_names, end.basis.wet_freq_hz):
        assert f1[name] * (1 - 1e-9) <= fh <= f1[name] * 1.03


# ---------------------------------------------------------------- energy
def _crossing(fam, model, *, rate_hz, velocity, rpy=UP, z0=-4.5, t_end=0.6, exact_ends=True,
              excite=True):
    ex = make(fam, velocity=velocity, force_model=model, viscous=False, gravity_mps2=0.0,
              modal_damping_ratio=0.0, integration_rate_hz=rate_hz,
              initial_position=(0, 0, z0), initial_rpy_deg=rpy, exact_ends=exact_ends)
    st = ex.initial_state()
    if excite:
        eta = np.zeros(ex.n_modes)
        eta[ex.mode_names.index('axial_1')] = 2e-4
        st = replace(st, eta=eta)
    E = [total_energy(ex, st)]
    rate = [0.0]
    cont = []
    states = [st]
    for _ in range(int(round(t_end * rate_hz))):
        st = ex.step(st, np.zeros(6))
        states.append(st)
        E.append(total_energy(ex, st))
        rate.append(ex.last_rate_work if ex.last_path == 'midpoint' else 0.0)
    for s_ in states:                     # ½ vᵀ A′(s) v ṡ, the continuous rate of dissipation
        imm = ex.immersion(s_.p, s_.q)
        v = np.concatenate([s_.nu, s_.eta_dot])
        cont.append(0.5 * float(v @ ex.tables(imm.s)[1] @ v) * float(imm.gradient @ s_.nu))
    s_path = [ex.immersion(s_.p, s_.q).s for s_ in states]
    ex.last_state = st
    return ex, np.array(E), np.array(rate), np.array(cont), np.array(s_path)


def test_energy_conserved_at_constant_s(paper_family):
    for exact_ends, tol in ((False, 1e-12), (True, 1e-9)):
        ex, E, _, _, s = _crossing(paper_family, 'momentum', rate_hz=1000.0, z0=-40.0,
                                   velocity=(2.0, 0.3, -0.2, 0.1, 0.2, -0.3), t_end=0.5,
                                   exact_ends=exact_ends)
        assert np.all(s == 1.0)
        assert np.max(np.abs(E - E[0])) <= tol * E[0]


def test_lagrange_conserves_energy_through_the_crossing(paper_family):
    ex, E, _, _, s = _crossing(paper_family, 'lagrange', rate_hz=1000.0,
                               velocity=(10.0, 0, 0, 0, 0, 0))
    assert s[0] == 1.0 and s[-1] == 0.0              # crossed completely
    # a translation along the axis: the discrete Lagrange term is exact (round-off and the
    # fixed-point tolerance)
    assert np.max(np.abs(E - E[0])) <= 1e-10 * E[0]
    # the kinetic energy of the fluid went into the body: speed up by √((M+A₁)/M) in 1-D
    assert E[-1] == pytest.approx(E[0], rel=1e-10)


def _slope(errs, dts):
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


def test_lagrange_energy_exact_while_turning(paper_family):
    """
    Lagrange: the energy of a tilted, pitching crossing is kept to round-off.

    Through both clamps of s; the discrete-gradient Lagrange term makes it exact, not only
    within the scheme's order.
    """
    for rate in (500.0, 1000.0):
        ex, E, _, _, s = _crossing(paper_family, 'lagrange', rate_hz=rate, rpy=(0, -70, 0),
                                   z0=-3.0, velocity=(8.0, 0, 1.0, 0, 0.6, 0), t_end=0.8,
                                   exact_ends=False)
        assert s.min() == 0.0 and s.max() == 1.0 and np.any((s > 0) & (s < 1))
        assert np.max(np.abs(E - E[0])) <= 1e-12 * E[0]         # measured 3e-14


def test_midpoint_scheme_is_second_order_while_s_varies(paper_family):
    """Position and velocity after 0.3 s with 0.06 < s < 0.5, against a 16 kHz reference."""
    ends, dts = [], []
    for rate in (1000.0, 2000.0, 4000.0, 16000.0):
        ex, _, _, _, s = _crossing(paper_family, 'lagrange', rate_hz=rate, rpy=(0, -70, 0),
                                   z0=-0.3, velocity=(4.0, 0, 1.0, 0, 0, 0), t_end=0.3,
                                   exact_ends=False, excite=False)
        assert 0.0 < s.min() and s.max() < 1.0
        ends.append(np.concatenate([ex.last_state.p, ex.last_state.nu]))
        dts.append(1 / rate)
    errs = [np.max(np.abs(e - ends[-1])) for e in ends[:-1]]
    slope = _slope(errs, dts[:-1])
    assert 1.8 < slope < 2.2, (errs, slope)                     # measured 1.94


def test_momentum_loses_exactly_its_dissipation(paper_family):
    """
    Momentum: a tail-first entry loses exactly the model's ½ vᵀȦv.

    With a lateral velocity A rises and ½ vᵀȦv > 0 is lost to the splash: the discrete
    loss is exactly Σ ½ v₀ᵀΔBv₁, and converges to ∫ ½ vᵀȦv dt at second order.
    """
    errs, dts = [], []
    for rate in (500.0, 1000.0, 2000.0):
        ex, E, rate_w, cont, s = _crossing(paper_family, 'momentum', rate_hz=rate, z0=0.3,
                                           velocity=(-5.0, 0, 2.0, 0, 0, 0), t_end=0.3,
                                           excite=False)
        assert 0.3 < s.min() and s.max() < 0.8 and s[-1] > s[0]
        assert abs((E[-1] - E[0]) - rate_w.sum()) <= 1e-12 * E[0]
        lost = E[0] - E[-1]
        assert lost > 0.05 * E[0]                                # measured 0.056
        dt = 1 / rate
        d_cont = float(np.sum(0.5 * (cont[1:] + cont[:-1])) * dt)
        errs.append(abs(lost - d_cont) / lost)
        dts.append(dt)
    slope = _slope(errs, dts)
    assert 1.7 < slope < 2.3, (errs, slope)                     # measured 1.96
    assert errs[1] < 1e-5                                        # measured 3.2e-6 at 1 kHz


# ---------------------------------------------------------------- closed forms of the crossing
def test_free_axial_crossing_closed_forms(paper_family):
    """No axial coordinate: surge alone (bending does not couple to it by symmetry)."""
    for model in ('momentum', 'lagrange'):
        ex = make(paper_family, velocity=(10.0, 0, 0, 0, 0, 0), force_model=model,
                  viscous=False, gravity_mps2=0.0, max_mode_frequency_hz=60.0,
                  initial_position=(0, 0, -4.5), initial_rpy_deg=UP)
        assert 'axial_1' not in ex.mode_names
        st = ex.initial_state()
        m0 = ex.mass_matrix(1.0)[0, 0]
        for _ in range(600):
            st = ex.step(st, np.zeros(6))
            s = ex.immersion(st.p, st.q).s
            m = ex.mass_matrix(s)[0, 0]
            v = st.nu[0]
            if model == 'momentum':
                assert m * v == pytest.approx(m0 * 10.0, rel=1e-10)
            else:
                assert m * v * v == pytest.approx(m0 * 100.0, rel=1e-10)
        assert s == 0.0
        expect = 10.0 * (m0 / ex.mass if model == 'momentum' else np.sqrt(m0 / ex.mass))
        assert st.nu[0] == pytest.approx(expect, rel=1e-10)


@pytest.mark.parametrize('model,factor', [('momentum', 1.0), ('lagrange', 0.5)])
def test_rate_force_at_constant_velocity(paper_family, model, factor):
    ex = make(paper_family, force_model=model, viscous=False, gravity_mps2=0.0,
              max_mode_frequency_hz=60.0, initial_rpy_deg=UP)
    V = 6.0
    q = quaternion_from_rpy(0.0, -np.pi / 2, 0.0)
    z = np.zeros(ex.n_modes)
    nu = np.array([V, 0, 0, 0, 0, 0])
    # where the surge added mass changes: the tail disk (s < 0.1), the nose cone (s > 0.9)
    for s_mid in (0.03, 0.06, 0.93, 0.97):
        # the waterline station x_t + s L at z = 0 at mid-step, moving up at V
        zc = -(ex.x_tail + s_mid * ex.length)
        st0 = State(0, np.array([0, 0, zc - 0.5 * V * ex.dt]), q, nu, z, z)
        st1 = State(1, np.array([0, 0, zc + 0.5 * V * ex.dt]), q, nu, z, z)
        F = ex.rate_force(st0, st1)
        sdot = -V / ex.length
        closed = -factor * ex.tables(s_mid)[1][0, 0] * sdot * V
        assert F[0] == pytest.approx(closed, rel=1e-2)
        assert abs(F[0]) > 100.0                             # not a trivial zero

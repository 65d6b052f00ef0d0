"""The coupled stepper against closed forms and an independent static FE solve."""
from __future__ import annotations

import dataclasses

from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.runner import Runner
from hydroelastic_ros.core.dynamics.stepper import rotation_matrix, select_modes, Stepper
from hydroelastic_ros.core.modal.beam import interpolate, point_load_matrix
from hydroelastic_ros.core.modal.dofs import rigid_shapes
from hydroelastic_ros.core.modal.wet_modes import solve_modes
from hydroelastic_ros.io.files.basis import basis_from_result, load_basis
from hydroelastic_ros.io.files.body import parse_body
from hydroelastic_ros.io.files.build import beam_model, fluid_problem
from hydroelastic_ros.io.files.paths import CASE_A, shipped
import numpy as np
import pytest


@pytest.fixture(scope='module')
def basis():
    # the bare hull: the potential-flow model without the shipped viscous loads
    return dataclasses.replace(load_basis(shipped(CASE_A)), hydrodynamics=None)


def make(basis, **params):
    params.setdefault('gravity_mps2', 0.0)
    params.setdefault('max_mode_frequency_hz', 0.0)          # every mode of the basis
    return Stepper(basis, validate(params))


def run(st, wrench_fn, n):
    s = st.initial_state()
    out = []
    for k in range(n):
        w = wrench_fn(k)
        s = st.step(s, w)
        out.append(st.outputs(s, w))
    return s, out


def test_surge_acceleration_matches_mass_plus_added_mass(basis):
    st = make(basis, modal_damping_ratio=0.0)
    F = 1000.0
    s = st.initial_state()
    for _ in range(100):
        s = st.step(s, np.array([F, 0, 0, 0, 0, 0]))
    expected = F / (basis.mass_kg + basis.rigid_added_mass[0, 0]) * 0.1
    assert s.nu[0] == pytest.approx(expected, rel=1e-3)


def test_bit_identical_replay(basis):
    st = make(basis, gravity_mps2=9.80665)
    rng = np.random.default_rng(3)
    ws = rng.normal(0, 200, size=(300, 6))
    a, _ = run(st, lambda k: ws[k], 300)
    b, _ = run(make(basis, gravity_mps2=9.80665), lambda k: ws[k], 300)
    for f in ('p', 'q', 'nu', 'eta', 'eta_dot'):
        assert getattr(a, f).tobytes() == getattr(b, f).tobytes()


def test_block_advance_equals_single_steps(basis):
    st = make(basis, gravity_mps2=9.80665, linear_damping=[10.0] * 6)
    w = np.array([300.0, 20.0, -40.0, 1.0, 5.0, -3.0])
    s1 = st.advance(st.initial_state(), w, 250)
    s2 = st.initial_state()
    for _ in range(250):
        s2 = st.step(s2, w)
    for f in ('p', 'q', 'nu', 'eta', 'eta_dot'):
        np.testing.assert_allclose(getattr(s1, f), getattr(s2, f), rtol=1e-12, atol=1e-15)


def test_truncation_by_count_and_frequency(basis):
    f = basis.wet_freq_hz
    keep = select_modes(f, max_modes=3)
    assert np.allclose(np.sort(f[keep]), np.sort(f)[:3])
    keep = select_modes(f, max_frequency_hz=100.0)
    assert np.all(f[keep] <= 100.0) and keep.size == np.count_nonzero(f <= 100.0)
    st = make(basis, max_modes=4)
    assert st.n_modes == 4


def test_free_vibration_peaks_at_wet_frequencies(basis):
    """
    A 1 ms lateral pulse at the tail, then free vibration: peaks at the wet frequencies.

    The FFT of the tip deflection peaks at the first three wet x–z bending frequencies within
    0.5 %.
    """
    st = make(basis, modal_damping_ratio=0.0, max_mode_frequency_hz=400.0)
    n = 20000                                   # 20 s at 1 kHz: 0.05 Hz bins
    pulse = np.array([0, 0, 5000.0, 0, 0, 0])
    s = st.advance(st.initial_state(), pulse, 1)
    tip = np.empty(n)
    zero = np.zeros(6)
    for k in range(n):
        s = st.advance(s, zero, 1)
        tip[k] = st.tip_rows[2] @ s.eta
    win = np.hanning(n)
    spec = np.abs(np.fft.rfft(tip * win))
    freq = np.fft.rfftfreq(n, st.dt)
    names = list(st.mode_names)
    for number in (1, 2, 3):
        f_wet = float(st.omega[names.index(f'bend_z_{number}')] / (2 * np.pi))
        band = (freq > 0.9 * f_wet) & (freq < 1.1 * f_wet)
        i = np.flatnonzero(band)[np.argmax(spec[band])]
        # parabolic interpolation of the log spectrum around the peak bin
        a, b, c = np.log(spec[i - 1:i + 2])
        f_peak = freq[i] + 0.5 * (a - c) / (a - 2 * b + c) * (freq[1] - freq[0])
        assert f_peak == pytest.approx(f_wet, rel=5e-3), number


def test_inertia_relief_matches_direct_static_solve(basis):
    """
    Steady lateral force at the tail, damped: the tip converges to the inertia-relief solution.

    The tip deflection converges to the static inertia-relief solution of the same beam,
    solved directly (not from modes).
    """
    st = make(basis, modal_damping_ratio=0.3)
    F = np.array([0.0, 0.0, 2000.0, 0.0, 0.0, 0.0])
    s = st.advance(st.initial_state(), F, 3000)            # 3 s, ζ = 0.3
    tip_dyn = st.outputs(s, F).tip_deflection
    tip_modal_only = st.tip_rows @ s.eta
    # direct solve: K u = f − B T a,  Tᵀ B u = 0,  a = (TᵀBT)⁻¹ Tᵀ f,  B = M + A
    x = basis.nodes_x
    from hydroelastic_ros.core.modal.beam import assemble
    K, _ = assemble(x, basis.props, basis.beam_model)
    B = basis.mass_matrix + basis.added_mass_matrix
    T = rigid_shapes(x, 0.0)
    f = point_load_matrix(x, st.thrust_x, basis.beam_model, basis.props) @ F
    a = np.linalg.solve(T.T @ B @ T, T.T @ f)
    rhs = f - B @ T @ a
    BT = B @ T
    n = K.shape[0]
    aug = np.block([[K, BT], [BT.T, np.zeros((6, 6))]])
    sol = np.linalg.solve(aug, np.concatenate([rhs, np.zeros(6)]))
    u = sol[:n]
    rows = interpolate(x, np.array([st.tip_x]), basis.beam_model, basis.props)
    tip_static = rows['w'][0] @ u
    assert abs(tip_static) > 1e-7
    assert tip_dyn[2] == pytest.approx(tip_static, rel=0.01)
    # the retained modes alone converge to it too, within the truncation of the basis
    assert tip_modal_only[2] == pytest.approx(tip_static, rel=0.03)


HEAVY_FLUID_BODY = """
name: light_shell
fluid: {density_kg_m3: 1000.0}
geometry:
  segments:
    - {type: hemispherical_cap, radius_m: 0.25}
    - {type: cylinder, length_m: 2.5, radius_m: 0.25}
    - {type: hemispherical_cap, radius_m: 0.25}
structure:
  model: euler
  youngs_modulus_pa: 7.0e10
  poisson_ratio: 0.3
  wall_thickness_m: 0.002
  mass_per_length_kg_m: 8.0
mesh: {elements: 20, panels: 160}
"""


def test_added_mass_twenty_times_structural_mass_is_stable():
    body = parse_body(HEAVY_FLUID_BODY)
    res = solve_modes(beam_model(body), fluid_problem(body), n_panels=body.panels)
    b = basis_from_result(res, body=body)
    ratio = b.rigid_added_mass[2, 2] / b.mass_kg
    assert ratio > 20.0
    st = Stepper(b, validate({'gravity_mps2': 0.0, 'modal_damping_ratio': 0.0}))
    s = st.initial_state()
    F = np.array([0.0, 0.0, 100.0, 0.0, 0.0, 0.0])
    energy = []
    for k in range(5000):
        s = st.step(s, F if k < 10 else np.zeros(6))
        energy.append(0.5 * np.sum(s.eta_dot ** 2 + (st.omega * s.eta) ** 2))
    assert np.all(np.isfinite(s.eta)) and np.all(np.isfinite(s.nu))
    energy = np.array(energy[20:])
    assert np.ptp(energy) <= 1e-9 * energy.max()           # undamped modes: no growth
    # heave impulse 100 N × 10 ms → momentum shared with the coupled pitch (2×2 block)
    Mh = np.array([[b.mass_kg + b.rigid_added_mass[2, 2], b.rigid_added_mass[2, 4]],
                   [b.rigid_added_mass[4, 2], b.inertia_kgm2[1, 1] + b.rigid_added_mass[4, 4]]])
    v = np.linalg.solve(Mh, [1.0, 0.0])
    assert s.nu[2] == pytest.approx(v[0], rel=2e-2)


def test_convergence_order_in_dt(basis):
    """
    Rigid states converge at RK4's 4th order, the modal states at least at 2nd order.

    The modal states' gravity input turns with the body within a step and is held at its
    start/end mean (the commanded wrench is held exactly). Reference: 1/16 of the finest dt.
    """
    def final(rate):
        st = Stepper(basis, validate({'gravity_mps2': 9.80665, 'integration_rate_hz': rate,
                                      'publish_rate_hz': 50.0, 'max_mode_frequency_hz': 0.0}))
        s = st.initial_state()
        s = st.advance(s, np.array([200.0, 0, 0, 0, 40.0, 5.0]), int(rate * 2.0))
        return s
    ref = final(12800.0)
    # rigid: RK4 reaches round-off (1e-14) above ~800 Hz, so fit where it is above it
    rig_rates, mod_rates = np.array([50.0, 100.0, 200.0]), np.array([200.0, 400.0, 800.0, 1600.0])
    e_rig = [np.linalg.norm(final(r).nu - ref.nu) for r in rig_rates]
    e_mod = [np.linalg.norm(final(r).eta - ref.eta) for r in mod_rates]
    slope_rig = np.polyfit(np.log(1 / rig_rates), np.log(e_rig), 1)[0]
    slope_mod = np.polyfit(np.log(1 / mod_rates), np.log(e_mod), 1)[0]
    assert 3.5 < slope_rig < 4.5, slope_rig
    assert slope_mod > 1.8, slope_mod


def test_runner_zero_order_hold_and_timeout(basis):
    st = make(basis, command_timeout_s=0.01)
    r = Runner(st, t0_ns=1_000_000_000)
    ap = r.submit('', [100.0, 0, 0, 0, 0, 0], 1_000_000_000 + 2_500_000)   # 2.5 ms
    assert ap.step == 3 and ap.t_ns == 1_000_000_000 + 3_000_000
    r.advance_to(3)
    assert np.all(r.current_wrench() == [100.0, 0, 0, 0, 0, 0])
    r.advance_to(3 + 10)
    assert r.current_wrench()[0] == 100.0                     # age exactly the timeout
    r.advance_to(3 + 11)
    assert np.all(r.current_wrench() == 0.0) and r.policy.stats.timeouts == 1


def test_gravity_in_body_frame():
    q = np.array([0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)])   # +90° pitch: nose down
    R = rotation_matrix(q)
    np.testing.assert_allclose(R @ [1.0, 0, 0], [0, 0, -1.0], atol=1e-15)


@pytest.mark.parametrize('pure', [False, True])
def test_batched_collection_equals_step_by_step_emission(basis, monkeypatch, pure):
    """
    Runner.advance_collect (the replay's batched path) equals advance_to/emit_current.

    It gives exactly the outputs that advance_to/emit_current give (the node's path),
    compiled and pure Python.
    """
    if pure:
        monkeypatch.setenv('HYDROELASTIC_PURE_PYTHON', '1')
    cfg = validate({'gravity_mps2': 9.80665, 'command_timeout_s': 0.05,
                    'linear_damping': [20.0] * 6})
    cmds = [(3_000_000, [300.0, 0, 50.0, 0, 0, 0]), (41_500_000, [100.0, 20.0, -30.0, 0, 5.0, 0]),
            (41_700_000, [float('nan')] * 6), (90_000_000, [0.0, 0, 80.0, 0, 0, 1.0])]
    k_end = 400

    def runner():
        return Runner(Stepper(basis, cfg), t0_ns=0)

    a, seen = runner(), []
    for t, w in cmds:
        a.advance_to(a.step_at_or_after(t), lambda k, t_ns, o: seen.append((k, t_ns, o)))
        a.submit('', w, t)
    a.advance_to(k_end, lambda k, t_ns, o: seen.append((k, t_ns, o)))
    a.emit_current(lambda k, t_ns, o: seen.append((k, t_ns, o)))
    b, parts = runner(), []
    for t, w in cmds:
        parts.append(b.advance_collect(b.step_at_or_after(t)))
        b.submit('', w, t)
    parts.append(b.advance_collect(k_end))
    steps = np.concatenate([p.steps for p in parts])
    tip = np.concatenate([p.tip_deflection for p in parts])
    gen = np.concatenate([p.generalized_force for p in parts])
    eta = np.concatenate([p.eta for p in parts])
    n = min(len(seen), steps.size)
    assert n >= 90
    assert [s[0] for s in seen[:n]] == list(steps[:n])
    for i in range(n):
        assert np.array_equal(seen[i][2].tip_deflection, tip[i])
        assert np.array_equal(seen[i][2].generalized_force, gen[i])
        assert np.array_equal(seen[i][2].eta, eta[i])
    assert n == steps.size == len(seen) - 1          # advance_to + the final emit_current


def test_moving_the_tip_station_equals_configuring_it(basis):
    """
    Moving the tip station with set_tip_station equals configuring the stepper with it.

    The node moves tip_station_x at run time with set_tip_station: the same tip rows and
    static-correction rows as a stepper configured with that station.
    """
    a = make(basis, gravity_mps2=9.80665)
    b = make(basis, gravity_mps2=9.80665, tip_station_x=0.3)
    a.set_tip_station(0.3)
    for f in ('tip_rows', 'tip_resid_thrust', 'tip_resid_gravity'):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    with pytest.raises(ValueError, match='tip_station_x'):
        a.set_tip_station(99.0)


def test_outputs_of_one_row_are_the_bits_of_a_window(basis):
    """The live node's one-row outputs equal the replay's window rows, bit for bit."""
    st = Stepper(basis, validate({'gravity_mps2': 9.80665}))
    rng = np.random.default_rng(7)
    q = rng.normal(size=(64, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    eta = rng.normal(0, 1e-3, (64, st.n_modes))
    W = rng.normal(0, 300, (64, 6))
    gen, tip = st.output_loads(q, eta, W)
    for i in range(64):
        g1, t1 = st.output_loads(q[i], eta[i], W[i])
        assert np.array_equal(g1[0], gen[i]) and np.array_equal(t1[0], tip[i])

"""The compiled block stepper (core/dynamics/fast.py + _blockstep.c) against the Python stepper."""
from __future__ import annotations

import subprocess
import sys
import threading

from hydroelastic_ros.core.dynamics import fast
from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.runner import Runner
from hydroelastic_ros.core.dynamics.state import State
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import CASE_A, shipped
import numpy as np
import pytest

FIELDS = ('p', 'q', 'nu', 'eta', 'eta_dot')
TOL = 1e-12

# a realistic configuration: gravity and buoyancy (the basis has a longitudinal
# centre-of-buoyancy offset and ρV ≠ m), linear and quadratic damping, truncation, a
# non-level initial attitude
MANOEUVRE = {'gravity_mps2': 9.80665, 'max_modes': 12, 'max_mode_frequency_hz': 0.0,
             'modal_damping_ratio': 0.03,
             'linear_damping': [40.0, 120.0, 120.0, 8.0, 60.0, 60.0],
             'quadratic_damping': [25.0, 300.0, 300.0, 2.0, 40.0, 40.0],
             'initial_rpy_deg': [4.0, -12.0, 25.0]}
OTHER = [
    # no gravity (no restoring, no modal weight), no damping, all modes, undamped modes
    {'gravity_mps2': 0.0, 'modal_damping_ratio': 0.0},
    # truncation by frequency, per-mode damping, thrust point and tip station moved
    {'gravity_mps2': 9.80665, 'max_mode_frequency_hz': 1000.0, 'max_modes': 10,
     'modal_damping_ratios': [0.01 * (i + 1) for i in range(10)], 'thrust_point_x': -0.9,
     'tip_station_x': 1.3, 'linear_damping': [0.0, 50.0, 0.0, 0.0, 0.0, 10.0],
     'initial_rpy_deg': [0.0, 30.0, 0.0]},
    # only quadratic damping, high rate
    {'integration_rate_hz': 4000.0, 'quadratic_damping': [10.0] * 6,
     'initial_rpy_deg': [-20.0, 5.0, 90.0]},
]


@pytest.fixture(scope='module')
def basis():
    return load_basis(shipped(CASE_A))


@pytest.fixture(autouse=True)
def _compiled_enabled(monkeypatch):
    monkeypatch.delenv(fast.ENV_DISABLE, raising=False)


def schedule(seconds: float, rate_hz: float, seed: int = 7):
    """
    Return (wrench, n_steps) segments of a varied manoeuvre.

    Surge thrust with lateral forces and moments, changing every 1..250 steps, with
    zero-wrench coasting segments.
    """
    rng = np.random.default_rng(seed)
    total = int(round(seconds * rate_hz))
    segs, done = [], 0
    while done < total:
        n = min(int(rng.integers(1, 251)), total - done)
        if rng.random() < 0.15:
            w = np.zeros(6)
        else:
            w = np.concatenate([[rng.uniform(200.0, 2500.0)], rng.normal(0.0, 150.0, 2),
                                rng.normal(0.0, 20.0, 1), rng.normal(0.0, 200.0, 2)])
        segs.append((w, n))
        done += n
    return segs


def run_compiled(st: Stepper, segs, state=None):
    s = st.initial_state() if state is None else state
    for w, n in segs:
        s = st.advance(s, w, n)
    return s


def run_python(st: Stepper, segs, state=None):
    s = st.initial_state() if state is None else state
    for w, n in segs:
        for _ in range(n):
            s = st.step(s, w)
    return s


def rel_err(a: State, b: State) -> dict:
    out = {}
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        out[f] = float(np.max(np.abs(x - y)) / max(np.max(np.abs(y)), 1e-300))
    return out


def test_library_is_built_and_found():
    path = fast.library_path()
    assert path is not None, 'hydroelastic_ros/core/dynamics/_blockstep*.so missing: reinstall ' \
                             'the ' \
                             'package (pip install -e .) to build the extension'
    assert fast.load_library() is not None
    assert fast.available()


def test_ten_second_manoeuvre_matches_python(basis):
    st = Stepper(basis, validate(MANOEUVRE))
    assert st.compiled is not None and st.n_modes == 12
    segs = schedule(10.0, 1000.0)
    a = run_compiled(st, segs)
    b = run_python(st, segs)
    assert a.step == b.step == 10000
    err = rel_err(a, b)
    assert max(err.values()) <= TOL, err
    # the manoeuvre is not trivial: moved, turned, flexed
    assert np.linalg.norm(b.p - st.initial_state().p) > 5.0
    assert np.max(np.abs(b.eta)) > 0.0 and np.all(np.isfinite(b.eta))


@pytest.mark.parametrize('params', OTHER)
def test_other_configurations_match_python(basis, params):
    st = Stepper(basis, validate(params))
    assert st.compiled is not None
    segs = schedule(2.0, st.config.integration_rate_hz, seed=11)
    err = rel_err(run_compiled(st, segs), run_python(st, segs))
    assert max(err.values()) <= TOL, err


def test_trajectory_matches_at_every_segment_end(basis):
    """Not only the end state: every intermediate state agrees (no error cancellation)."""
    st = Stepper(basis, validate(MANOEUVRE))
    a = b = st.initial_state()
    for w, n in schedule(3.0, 1000.0, seed=5):
        a = st.advance(a, w, n)
        for _ in range(n):
            b = st.step(b, w)
        err = rel_err(a, b)
        assert max(err.values()) <= TOL, (a.step, err)


def test_runner_matches_python(basis, monkeypatch):
    """Runner (segments cut at publish steps, commands and the timeout) on both paths."""
    def outputs(st):
        r = Runner(st)
        res = []

        def cb(k, t, o):
            res.append((k, o.p.copy(), o.eta.copy(), o.generalized_force))

        for i, (w, n) in enumerate(schedule(1.5, 1000.0, seed=3)[:12]):
            r.submit('base_link', w, r.t_of(r.state.step) + 333_333 * (i % 3))
            r.advance_to(r.state.step + n, cb)
        r.advance_to(r.state.step + 900, cb)      # past the 0.5 s command timeout
        return res

    a = outputs(Stepper(basis, validate(MANOEUVRE)))
    monkeypatch.setenv(fast.ENV_DISABLE, '1')
    st = Stepper(basis, validate(MANOEUVRE))
    assert st.compiled is None
    b = outputs(st)
    assert [x[0] for x in a] == [x[0] for x in b]
    for (_, pa, ea, ga), (_, pb, eb, gb) in zip(a, b):
        np.testing.assert_allclose(pa, pb, rtol=TOL, atol=0.0)
        np.testing.assert_allclose(ea, eb, rtol=TOL, atol=TOL * np.max(np.abs(eb)))
        np.testing.assert_allclose(ga, gb, rtol=TOL, atol=TOL * np.max(np.abs(gb)))


def test_deterministic_bit_identical(basis):
    segs = schedule(2.0, 1000.0, seed=9)
    a = run_compiled(Stepper(basis, validate(MANOEUVRE)), segs)
    st = Stepper(basis, validate(MANOEUVRE))
    b = run_compiled(st, segs)
    c = run_compiled(st, segs)           # same stepper again (reused work buffers)
    for f in FIELDS:
        assert getattr(a, f).tobytes() == getattr(b, f).tobytes() == getattr(c, f).tobytes()


def test_block_split_does_not_matter(basis):
    """Taking n steps in one call equals the same steps split over calls, bit for bit."""
    st = Stepper(basis, validate(MANOEUVRE))
    w = np.array([900.0, 30.0, -60.0, 5.0, 40.0, -25.0])
    one = st.advance(st.initial_state(), w, 500)
    s = st.initial_state()
    for n in (1, 2, 97, 150, 250):
        s = st.advance(s, w, n)
    for f in FIELDS:
        assert getattr(one, f).tobytes() == getattr(s, f).tobytes()


def test_states_are_independent_copies(basis):
    st = Stepper(basis, validate(MANOEUVRE))
    w = np.array([1000.0, 0.0, 0.0, 0.0, 50.0, 0.0])
    s0 = st.initial_state()
    before = {f: getattr(s0, f).copy() for f in FIELDS}
    s1 = st.advance(s0, w, 10)
    snap = {f: getattr(s1, f).copy() for f in FIELDS}
    st.advance(s1, w, 10)
    st.advance(s0, -w, 10)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(s0, f), before[f])
        np.testing.assert_array_equal(getattr(s1, f), snap[f])
    # a state whose arrays were replaced (not views of the last output) is read afresh
    import dataclasses
    s1b = dataclasses.replace(s1, nu=np.zeros(6))
    ref = s1b
    for _ in range(5):
        ref = st.step(ref, w)
    err = rel_err(st.advance(s1b, w, 5), ref)
    assert max(err.values()) <= TOL


def test_threads_share_one_stepper(basis):
    st = Stepper(basis, validate(MANOEUVRE))
    segs = [schedule(0.5, 1000.0, seed=s) for s in range(4)]
    expected = [run_compiled(st, sg) for sg in segs]
    got = [None] * 4

    def work(i):
        got[i] = run_compiled(st, segs[i])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for e, g in zip(expected, got):
        for f in FIELDS:
            assert getattr(e, f).tobytes() == getattr(g, f).tobytes()


@pytest.mark.parametrize('value', ['1', 'true', 'YES', 'on'])
def test_env_var_falls_back_to_python(basis, monkeypatch, value):
    monkeypatch.setenv(fast.ENV_DISABLE, value)
    assert not fast.available()
    st = Stepper(basis, validate(MANOEUVRE))
    assert st.compiled is None and fast.block_stepper(st) is None
    w = np.array([800.0, 10.0, 0.0, 0.0, 20.0, 0.0])
    a = st.advance(st.initial_state(), w, 50)
    b = run_python(st, [(w, 50)])
    for f in FIELDS:
        assert getattr(a, f).tobytes() == getattr(b, f).tobytes()


def test_env_var_zero_keeps_compiled(basis, monkeypatch):
    monkeypatch.setenv(fast.ENV_DISABLE, '0')
    assert Stepper(basis, validate({})).compiled is not None


def test_missing_library_falls_back(basis, monkeypatch):
    monkeypatch.setattr(fast, '_lib', None)
    monkeypatch.setattr(fast, '_lib_error', None)
    monkeypatch.setattr(fast, 'library_path', lambda: None)
    st = Stepper(basis, validate({}))
    assert st.compiled is None and not fast.available()
    s = st.advance(st.initial_state(), np.ones(6), 3)
    assert s.step == 3


def test_zero_and_negative_n(basis):
    st = Stepper(basis, validate(MANOEUVRE))
    s0 = st.initial_state()
    w = np.ones(6)
    assert st.advance(s0, w, 0) is s0
    assert st.compiled(s0, w, 0) is s0
    assert st.compiled(s0, w, -3) is s0
    s1 = st.compiled(s0, w, 1)
    assert s1.step == 1
    assert max(rel_err(s1, st.step(s0, w)).values()) <= TOL


def test_bad_shapes_raise_not_crash(basis):
    st = Stepper(basis, validate(MANOEUVRE))
    s0 = st.initial_state()
    with pytest.raises(ValueError):
        st.compiled(s0, np.ones(5), 1)
    with pytest.raises(ValueError):
        st.compiled(State(0, s0.p, s0.q, s0.nu, np.zeros(st.n_modes + 1), s0.eta_dot),
                    np.ones(6), 1)


def _with(s: State, **kw) -> State:
    d = {f: getattr(s, f).copy() for f in FIELDS}
    d.update(kw)
    return State(step=s.step, **d)


def _both(st, s, w, n):
    """Return (result or exception) of the compiled and the Python path."""
    res = []
    for fn in (lambda: st.advance(s, w, n), lambda: run_python(st, [(w, n)], state=s)):
        try:
            res.append(fn())
        except ValueError as exc:
            res.append(exc)
    return res


@pytest.mark.parametrize('case', ['q_nan', 'q_zero', 'nu_nan', 'wrench_nan', 'eta_nan',
                                  'p_inf', 'nu_inf'])
def test_nan_state_handled_like_python(basis, case):
    st = Stepper(basis, validate(MANOEUVRE))
    s = st.advance(st.initial_state(), np.array([500.0, 0, 0, 0, 10.0, 0]), 20)
    w = np.array([500.0, 0, 0, 0, 10.0, 0])
    if case == 'q_nan':
        s = _with(s, q=np.array([np.nan, 0.0, 0.0, 1.0]))
    elif case == 'q_zero':
        s = _with(s, q=np.zeros(4))
    elif case == 'nu_nan':
        s = _with(s, nu=np.array([np.nan, 0, 0, 0, 0, 0]))
    elif case == 'wrench_nan':
        w = np.array([np.nan, 0, 0, 0, 0, 0])
    elif case == 'eta_nan':
        eta = s.eta.copy()
        eta[2] = np.nan
        s = _with(s, eta=eta)
    elif case == 'p_inf':
        s = _with(s, p=np.array([np.inf, 0.0, -10.0]))
    elif case == 'nu_inf':
        s = _with(s, nu=np.array([0, 0, 0, np.inf, 0, 0]))
    for n in (1, 5):
        c, p = _both(st, s, w, n)
        assert type(c) is type(p), (case, n, c, p)
        if isinstance(p, Exception):
            assert str(c) == str(p)
            continue
        for f in FIELDS:
            x, y = getattr(c, f), getattr(p, f)
            np.testing.assert_array_equal(np.isnan(x), np.isnan(y))
            fin = np.isfinite(y)
            np.testing.assert_array_equal(x[~fin], y[~fin])
            np.testing.assert_allclose(x[fin], y[fin], rtol=TOL, atol=1e-300)
    # the stepper still works afterwards
    good = st.advance(st.initial_state(), w if np.all(np.isfinite(w)) else np.ones(6), 3)
    assert np.all(np.isfinite(good.nu))


def _tick_diverged(st: Stepper, s: State, limits) -> bool:
    """Tell whether hydro_block_tick (no step) finds ``s`` diverged under ``limits``."""
    import ctypes
    from hydroelastic_ros.core.dynamics.block_layout import ctypes_struct
    own = fast.OwnBlock(st.compiled)
    own.load(s, np.zeros(6), np.zeros(3))
    state, out = np.empty(own.buf.size), np.empty(st.n_modes + 3)
    eta_limit = np.ascontiguousarray(limits[1], dtype=np.float64)
    args = ctypes_struct('hydro_tick_args')(0, st.output_matrix.ctypes.data, state.ctypes.data,
                                            out.ctypes.data, limits[0], eta_limit.ctypes.data)
    tick = ctypes.CFUNCTYPE(ctypes.c_longlong, ctypes.c_void_p, ctypes.c_void_p)(
        own.tick_address)
    ok = tick(own.address, ctypes.addressof(args))
    assert np.array_equal(state, own.buf, equal_nan=True)    # n = 0: the state loaded
    return not ok


def test_the_tick_tests_the_runners_divergence_bounds_bit_for_bit(basis):
    """
    hydro_block_tick's divergence test is Runner.diverged's, at the bounds' last bits.

    A speed whose square is the bound exactly is not diverged, the next float up is; the
    sum is (u u + v v) + w w, so a state whose other order of summation falls on the other
    side of the bound is judged as the runner judges it; a modal amplitude at its bound is
    not diverged, the next float up (either sign) is; a non-finite number is.
    """
    st = Stepper(basis, validate(MANOEUVRE))
    r = Runner(st)
    limits = r.divergence_limits()
    assert limits[0] == 1500.0 * 1500.0
    assert np.array_equal(limits[1], r.modal_amplitude_limits())
    s0 = st.advance(st.initial_state(), np.array([500.0, 0, 0, 0, 10.0, 0]), 20)
    lim = limits[1]
    j = int(np.argmin(lim))
    up = np.nextafter(1500.0, np.inf)
    cases = [_with(s0, nu=np.array([1500.0, 0, 0, 0.3, 0, 0])),
             _with(s0, nu=np.array([0, up, 0, 0, 0, 0])),
             _with(s0, nu=np.array([0, 0, -up, 0, 0, 0]))]
    rng = np.random.default_rng(11)
    orders = 0
    while orders < 20:        # states where the two summation orders disagree at the bound
        u, v, w = rng.uniform(800.0, 900.0, 3)
        w = np.sqrt(limits[0] - (u * u + v * v)) + rng.integers(-3, 4) * 1e-13
        a, b = (u * u + v * v) + w * w, u * u + (v * v + w * w)
        if (a > limits[0]) != (b > limits[0]):
            cases.append(_with(s0, nu=np.array([u, v, w, 0, 0, 0])))
            orders += 1
    for sign in (1.0, -1.0):
        for x in (lim[j], np.nextafter(lim[j], np.inf)):
            eta = s0.eta.copy()
            eta[j] = sign * x
            cases.append(_with(s0, eta=eta))
    cases.append(_with(s0, p=np.array([np.nan, 0.0, 0.0])))
    got = [_tick_diverged(st, c, limits) for c in cases]
    want = [r.diverged(c) for c in cases]
    assert got == want
    assert want[:3] == [False, True, True] and want[-5:] == [False, True, False, True, True]
    assert 0 < sum(want[3:23]) < 20              # both sides of the bound among them


def test_core_fast_does_not_import_rclpy():
    code = ('import sys, hydroelastic_ros.core.dynamics.fast as f, '
            'hydroelastic_ros.core.dynamics.stepper; '
            'assert f.load_library() is not None; '
            'assert not any(m == "rclpy" or m.startswith("rclpy.") for m in sys.modules)')
    subprocess.run([sys.executable, '-c', code], check=True)


# ---------------------------------------------------------------------- vehicle loads
def _vehicle(basis, r_g=(0.0, 0.0, -0.02)):
    """Return the basis with strips of its own radius, hull lift, four tail fins, a low cg."""
    import copy

    from hydroelastic_ros.core.loads.hydrodynamics import Fin, HullHydrodynamics
    x = np.asarray(basis.nodes_x, dtype=float)
    D = 2 * np.sqrt(np.asarray(basis.displaced_line_density) / (np.pi * basis.density_kg_m3))
    hyd = HullHydrodynamics(
        density_kg_m3=float(basis.density_kg_m3), axial_cd=0.25,
        axial_area_m2=float(np.pi * D.max() ** 2 / 4), strip_x_m=0.5 * (x[1:] + x[:-1]),
        strip_length_m=np.diff(x), strip_diameter_m=D,
        strip_cdc=np.linspace(0.9, 1.2, x.size - 1), hull_lift_coefficient=0.4,
        hull_lift_area_m2=0.3, hull_lift_x_m=-0.5,
        fins=tuple(Fin(f'f{i}', float(x[2]), roll, 0.08, 3.0, 18.0, 0.4, cd0=0.01)
                   for i, roll in enumerate((0.0, 90.0, 180.0, 270.0))))
    b = copy.copy(basis)
    object.__setattr__(b, 'hydrodynamics', hyd)
    object.__setattr__(b, 'centre_of_gravity_m', np.array(r_g))
    return b


VEHICLE = [dict(MANOEUVRE, current_velocity=[0.4, -0.3, 0.1]),
           {'gravity_mps2': 9.80665, 'max_mode_frequency_hz': 0.0, 'modal_damping_ratio': 0.0,
            'initial_rpy_deg': [10.0, 20.0, -30.0]},
           {'gravity_mps2': 0.0, 'max_modes': 1, 'integration_rate_hz': 4000.0}]


@pytest.mark.parametrize('params', VEHICLE)
def test_vehicle_loads_bit_identical_to_python(basis, params):
    """
    Step the strip loads, fins, hull lift, r_g and a current in C and Python: bit for bit.

    At every segment end (the loads-on path sums left to right in both).
    """
    st = Stepper(_vehicle(basis), validate(params))
    assert st.compiled is not None and st.loads is not None
    a = b = st.initial_state()
    for w, n in schedule(2.0, st.config.integration_rate_hz, seed=13)[:10]:
        a = st.advance(a, w, n)
        for _ in range(n):
            b = st.step(b, w)
        for f in FIELDS:
            assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), (a.step, f)
    assert np.all(np.isfinite(a.nu)) and np.max(np.abs(a.eta)) > 0


def test_current_change_applies_at_the_next_advance(basis):
    """Assigning stepper.config (the node does on a parameter change) moves the current."""
    from dataclasses import replace
    st = Stepper(_vehicle(basis, r_g=(0.0, 0.0, 0.0)), validate({'gravity_mps2': 0.0}))
    s0 = st.initial_state()
    a = st.advance(s0, np.zeros(6), 50)
    assert np.all(a.nu == 0.0)
    st.config = replace(st.config, current_velocity=(0.0, 1.0, 0.0))
    b = st.advance(s0, np.zeros(6), 50)
    c = s0
    for _ in range(50):
        c = st.step(c, np.zeros(6))
    assert b.nu[1] > 0 and b.nu.tobytes() == c.nu.tobytes()


@pytest.mark.parametrize('params', [MANOEUVRE, OTHER[0], OTHER[1]])
def test_compiled_outputs_match_numpy_and_come_with_the_step(basis, params, monkeypatch):
    """
    The outputs in C (generalized force, tip deflection): numpy's formula to rounding.

    A row gives the same bits alone, among many and as the outputs the step computed with
    the state it returned; a moved tip station reaches the C outputs.
    """
    st = Stepper(basis, validate(params))
    assert st.compiled is not None and st.compiled.has_outputs
    monkeypatch.setenv(fast.ENV_DISABLE, '1')
    ref = Stepper(basis, validate(params))
    assert ref.compiled is None
    rng = np.random.default_rng(11)
    q = rng.normal(size=(40, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    eta = rng.normal(0, 1e-3, (40, st.n_modes))
    W = rng.normal(0, 300, (40, 6))
    for x_tip in (None, float(basis.x_nose_m) - 0.37 * float(basis.length_m)):
        if x_tip is not None:
            st.set_tip_station(x_tip)
            ref.set_tip_station(x_tip)
        gen, tip = st.output_loads(q, eta, W)
        g_ref, t_ref = ref.output_loads(q, eta, W)
        assert np.max(np.abs(gen - g_ref)) <= 1e-13 * np.max(np.abs(g_ref))
        assert np.max(np.abs(tip - t_ref)) <= 1e-13 * np.max(np.abs(t_ref))
        for i in (0, 17, 39):
            g1, t1 = st.output_loads(q[i], eta[i], W[i])
            assert np.array_equal(g1[0], gen[i]) and np.array_equal(t1[0], tip[i])
        # the outputs computed with a step are those of the state it returned, bit for bit
        s = st.advance(st.initial_state(), W[3], 9)
        got = st.compiled.outputs_of(s, W[3])
        assert got is not None and st.compiled.outputs_of(s, W[4]) is None
        g2, t2 = st.output_loads(s.q, s.eta, W[3])
        out = st.outputs(s, W[3])
        assert np.array_equal(out.generalized_force, g2[0])
        assert np.array_equal(out.tip_deflection, t2[0])
        other = st.outputs(s, W[4])           # another wrench: computed, not the step's
        assert np.array_equal(other.generalized_force, st.output_loads(s.q, s.eta, W[4])[0][0])
        assert not np.array_equal(other.generalized_force, out.generalized_force)

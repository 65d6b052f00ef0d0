"""The runner's reset epochs and its non-finite policy, on the node's and the replay's paths."""
from __future__ import annotations

from hydroelastic_ros.core.dynamics import fast
from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.runner import DivergenceBounds, Runner, state_is_finite
from hydroelastic_ros.core.dynamics.state import State
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import CASE_A, shipped
import numpy as np
import pytest


@pytest.fixture(scope='module')
def basis():
    return load_basis(shipped(CASE_A))


# a stiff quadratic damping makes RK4 diverge within a few steps of a large command
DIVERGING = {'gravity_mps2': 0.0, 'quadratic_damping': [1e9] * 6, 'max_force_n': 1e9,
             'max_torque_nm': 1e9, 'command_timeout_s': 10.0}
BLOW_UP = [1e9, 0.0, 1e9, 0.0, 0.0, 0.0]
GENTLE = [50.0, 0.0, 0.0, 0.0, 0.0, 0.0]
CMDS = [(10_000_000, BLOW_UP), (200_000_000, GENTLE)]
K_END = 400


def _node_path(basis, cfg):
    r, seen = Runner(Stepper(basis, cfg), t0_ns=0), []

    def cb(k, t_ns, out):
        seen.append((k, t_ns, out))
    for t, w in CMDS:
        r.advance_to(r.step_at_or_after(t), cb)
        r.submit('', w, t)
    r.advance_to(K_END, cb)
    r.emit_current(cb)
    return r, seen


def _replay_path(basis, cfg):
    r, stretches = Runner(Stepper(basis, cfg), t0_ns=0), []
    for t, w in CMDS:
        stretches += r.advance_states(r.step_at_or_after(t))
        r.submit('', w, t)
    stretches += r.advance_states(K_END)
    c = r.collect_outputs(stretches)
    return r, c


@pytest.mark.parametrize('pure', [False, True])
def test_nonfinite_state_resets_at_a_publish_step_on_both_paths(basis, monkeypatch, pure):
    if pure:
        monkeypatch.setenv('HYDROELASTIC_PURE_PYTHON', '1')
    cfg = validate(DIVERGING)
    a, seen = _node_path(basis, cfg)
    b, c = _replay_path(basis, cfg)
    assert a.nonfinite_resets == b.nonfinite_resets == 1
    assert [e.reason for e in a.events] == ['nonfinite']
    assert list(a.events) == list(b.events)
    k_reset = a.events[0].t_ns // a.dt_ns
    assert k_reset % a.spp == 0 and k_reset * a.dt_ns > CMDS[0][0]
    # the node path emitted the last step once more (emit_current): otherwise step for step
    assert [s[0] for s in seen[:-1]] == list(c.steps)
    for i, (k, t_ns, out) in enumerate(seen[:-1]):
        assert t_ns == c.t_ns[i]
        for name in ('p', 'q', 'nu', 'eta', 'eta_dot', 'generalized_force', 'tip_deflection'):
            assert np.array_equal(getattr(out, name), getattr(c, name)[i]), (k, name)
    # nothing non-finite was emitted, and the reset step carries the initial state
    assert np.isfinite(c.p).all() and np.isfinite(c.tip_deflection).all()
    i = list(c.steps).index(k_reset)
    s0 = a.stepper.initial_state()
    np.testing.assert_array_equal(c.p[i], s0.p)
    np.testing.assert_array_equal(c.eta[i], s0.eta)
    # the diverging command was dropped; the later, gentle one still took effect
    assert c.nu[i + 1:, 0].max() > 0.0 and np.abs(c.nu[i + 1:]).max() < 1.0


def test_request_reset_starts_a_new_epoch_after_every_emitted_output(basis):
    cfg = validate({'gravity_mps2': 0.0})
    r, seen = Runner(Stepper(basis, cfg), t0_ns=5_000_000_000), []
    r.submit('', [400.0, 0.0, 300.0, 0.0, 50.0, 0.0], r.t0_ns)
    r.advance_to(40, lambda k, t, o: seen.append((t, o)))
    r.emit_current(lambda k, t, o: seen.append((t, o)))      # step 40 is a publish step
    last = seen[-1][0]
    t_epoch = r.reset()
    assert r.epoch == 1 and r.epoch_t_ns == t_epoch > last
    assert [e.reason for e in r.events] == ['request'] and r.nonfinite_resets == 0
    after = []
    r.advance_to(8, lambda k, t, o: after.append((t, o)))
    assert after[0][0] == t_epoch
    s0 = r.stepper.initial_state()
    np.testing.assert_array_equal(after[0][1].p, s0.p)
    np.testing.assert_array_equal(after[0][1].nu, np.zeros(6))
    assert all(t > last for t, _ in after)


def test_a_nonfinite_initial_state_is_refused(basis, monkeypatch):
    st = Stepper(basis, validate({}))
    s0 = st.initial_state()
    monkeypatch.setattr(st, 'initial_state',
                        lambda: type(s0)(0, s0.p * np.nan, s0.q, s0.nu, s0.eta, s0.eta_dot))
    with pytest.raises(ValueError, match='initial state is not finite'):
        Runner(st)


def test_divergence_bounds_of_a_body(basis):
    """The body length from the beam stations; per mode, that length over its tip reach."""
    st = Stepper(basis, validate({}))
    r = Runner(st)
    assert r.bounds == DivergenceBounds(deflection_m=basis.x_nose_m - basis.x_tail_m,
                                        speed_m_s=1500.0)
    reach = np.abs(st.tip_rows).max(axis=0)
    lim = r.modal_amplitude_limits()
    assert np.array_equal(lim[reach > 0], r.bounds.deflection_m / reach[reach > 0])
    assert np.all(np.isinf(lim[reach == 0]))
    st.set_tip_station(0.5 * (basis.x_tail_m + basis.x_nose_m))   # follows the tip station
    assert np.array_equal(r.modal_amplitude_limits(), r.bounds.amplitude_limits(st.tip_rows))
    assert not np.array_equal(r.modal_amplitude_limits(), lim)


def test_divergence_bounds_compare_numbers_alike_for_one_state_and_for_rows(basis):
    """At a bound is not diverged, one ulp beyond is; the node's and replay's tests agree."""
    r = Runner(Stepper(basis, validate({})))
    s0 = r.state
    k = s0.eta.size
    lim = r.modal_amplitude_limits()
    j = int(np.argmin(lim))
    up = np.nextafter

    def state(nu=(0.0, 0.0, 0.0), eta=None, p0=0.0):
        nu6 = np.array([*nu, 0.0, 0.0, 0.0])
        e = s0.eta.copy() if eta is None else eta
        return State(step=0, p=s0.p + p0, q=s0.q, nu=nu6, eta=e, eta_dot=s0.eta_dot)

    def at(i, v):
        e = np.zeros(k)
        e[i] = v
        return e

    cases = [(state(), False),
             (state(nu=(900.0, 1200.0, 0.0)), False),         # |v| = 1500 exactly
             (state(nu=(900.0, 1200.0, 1e-3)), True),
             (state(nu=(up(1500.0, 2000.0), 0.0, 0.0)), True),
             (state(nu=(0.0, 0.0, -1e200)), True),            # the square overflows: inf
             (state(eta=at(j, lim[j])), False),
             (state(eta=at(j, -up(lim[j], np.inf))), True),
             (state(p0=1e300), False),                        # a position is not bounded
             (state(p0=np.nan), True)]
    rows = np.array([np.concatenate((s.p, s.q, s.nu, s.eta, s.eta_dot)) for s, _ in cases])
    expect = [bad for _, bad in cases]
    assert list(r._diverged_rows(rows)) == expect
    assert [r.diverged(s) for s, _ in cases] == expect
    assert list(r._diverged_rows(rows[:2])) == [False, False]      # the all-clear shortcut


@pytest.fixture(scope='module')
def demo():
    from hydroelastic_ros.io.files.paths import default_basis_path
    return load_basis(default_basis_path())


def test_the_clamped_roll_torque_resets_as_diverged_on_both_paths(demo):
    """
    Issue 20 (9.5): 1e5 N m of roll on the demo vehicle, clamped to its derived 80.5 kN m.

    The body spins up until the rigid update diverges; at the publish step 188 its state is
    still finite, but with a speed of about 1e154 m/s, and was emitted (a tip deflection of
    3.2e21 m) before the non-finite reset at 192. It is now reset there, on both paths.
    """
    cfg = validate({})
    roll = [0.0, 0.0, 0.0, 1e5, 0.0, 0.0]
    a = Runner(Stepper(demo, cfg))
    applied = a.submit('base_link', roll, 0)
    assert applied.status == 'clamped' and applied.wrench[3] == pytest.approx(80.5e3, rel=1e-3)
    seen = []
    with np.errstate(all='ignore'):
        a.advance_to(300, lambda k, t, o: seen.append((k, o)))
    b = Runner(Stepper(demo, cfg))
    b.submit('base_link', roll, 0)
    with np.errstate(all='ignore'):
        c = b.collect_outputs(b.advance_states(300))
    for r in (a, b):
        assert r.nonfinite_resets == 1 and [(e.t_ns, e.reason) for e in r.events] == \
            [(188_000_000, 'nonfinite')]
        assert r.peak_tip < 0.01
    assert [k for k, _ in seen] == list(c.steps)
    for i, (k, o) in enumerate(seen):
        assert np.array_equal(o.nu, c.nu[i]) and np.array_equal(o.eta, c.eta[i])
    assert np.abs(c.tip_deflection).max() < 0.01 and np.abs(c.nu[:, :3]).max() < 300.0
    # without the bounds step 188 is finite: the bound, not a NaN, resets it
    st = Stepper(demo, cfg)
    with np.errstate(all='ignore'):
        s = st.advance(st.initial_state(), applied.wrench, 188)
    assert state_is_finite(s) and np.abs(s.nu[:3]).max() > 1e150


@pytest.mark.skipif(not fast.available(), reason='needs the compiled stepper')
def test_a_deferred_window_beyond_the_bounds_is_not_settled(basis):
    """The C call stops only at a non-finite number; settle() also refuses a diverged one."""
    for speed, ok in ((1500.0, True), (1e-3, False)):
        r = Runner(Stepper(basis, validate({'gravity_mps2': 0.0})))
        r.bounds = DivergenceBounds(deflection_m=r.bounds.deflection_m, speed_m_s=speed)
        r.submit('base_link', [200.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0)
        r.defer()
        r.advance_states(400)
        assert r.settle() is ok
        if not ok:                      # the exact path resets where the speed passes 1 mm/s
            r2 = Runner(Stepper(basis, validate({'gravity_mps2': 0.0})))
            r2.bounds = r.bounds
            r2.submit('base_link', [200.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0)
            c = r2.collect_outputs(r2.advance_states(400))
            assert r2.nonfinite_resets == 1 and np.all(np.abs(c.nu[:, 0]) <= 1e-3)


@pytest.mark.parametrize('rate', [1000.0, 250.0, 4000.0])
def test_the_timeout_step_is_where_the_policy_times_out(basis, rate):
    """
    Runner.timeout_step_after: the first step over which CommandPolicy.effective gives zero.

    Held times on and off the step grid and timeouts that are a whole number of steps (where
    the 1e-12 s tolerance of commands.timed_out decides) or not; the brute-force answer is
    the policy's own test, step by step from the held time.
    """
    from hydroelastic_ros.core.dynamics.commands import timed_out
    r = Runner(Stepper(basis, validate({'integration_rate_hz': rate})), t0_ns=0)
    rng = np.random.default_rng(5)
    dt = r.dt_ns
    for _ in range(60):
        k_held = int(rng.integers(0, 10 ** 6))
        held = (k_held * dt) * 1e-9 if rng.random() < 0.7 else float(rng.uniform(0, 1e3))
        timeout = (int(rng.integers(0, 3000)) * dt * 1e-9 if rng.random() < 0.5
                   else float(rng.uniform(0.0, 3.0)))
        r.set_command_limits(command_timeout_s=timeout)
        k = r.timeout_step_after(held)
        k0 = max(int(held * 1e9 // dt) - 2, 0)
        first = next(j for j in range(k0, k0 + 10 ** 7)
                     if timed_out((j * dt) * 1e-9 - held, timeout))
        assert k == first, (held, timeout)
        r.policy.hold(np.ones(6), held)
        assert not r.policy.effective((k * dt) * 1e-9).any()
        if (k - 1) * dt * 1e-9 >= held:
            assert r.policy.effective(((k - 1) * dt) * 1e-9).all()


def test_the_command_limits_hook_sets_the_clamps_and_the_timeout(basis):
    """
    Runner.set_command_limits: new clamps for the next command, a new timeout for the held.

    None leaves a limit as it was, and a bad value changes nothing (ValueError naming it).
    """
    from hydroelastic_ros.core.dynamics.stepping import configure
    st = Stepper(basis, validate({'max_force_n': 100.0, 'max_torque_nm': 10.0,
                                  'command_timeout_s': 1.0}))
    r = Runner(st, t0_ns=0)
    r.submit('', [50.0, 0, 0, 0, 0, 5.0], 0)
    assert r.current_wrench().tolist() == [50.0, 0, 0, 0, 0, 5.0]
    assert r.timeout_step() == r.timeout_step_after(0.0) > 1000
    r.set_command_limits(max_force_n=20.0, command_timeout_s=0.01)
    assert (r.policy.max_force_n, r.policy.max_torque_nm) == (20.0, 10.0)
    assert r.timeout_step() == r.timeout_step_after(0.0) == 11      # 1 kHz: 10 ms + a step
    applied = r.submit('', [50.0, -50.0, 0, 0, 0, 50.0], r.t_of(1))
    assert applied.status == 'clamped' and applied.wrench.tolist() == [20.0, -20.0, 0, 0, 0,
                                                                       10.0]
    for bad in ({'max_force_n': 0.0}, {'max_torque_nm': float('nan')},
                {'command_timeout_s': -1.0}, {'command_timeout_s': float('inf')}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            r.set_command_limits(**{'max_force_n': 5.0, **bad})
        assert (r.policy.max_force_n, r.policy.command_timeout_s) == (20.0, 0.01)
    # the stepper's hook: the clamps of 0 resolved from the body again
    cfg = configure(st, validate({'max_force_n': 0.0, 'max_torque_nm': 0.0}))
    assert cfg is st.config and cfg.max_force_n > 0.0 and cfg.max_torque_nm > 0.0

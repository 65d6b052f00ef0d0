"""The runner's reset epochs and its non-finite policy, on the node's and the replay's paths."""
from __future__ import annotations

from hydroelastic_ros.core.config import validate
from hydroelastic_ros.core.runner import Runner
from hydroelastic_ros.core.stepper import Stepper
from hydroelastic_ros.io.basis import load_basis
from hydroelastic_ros.io.paths import CASE_A, shipped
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

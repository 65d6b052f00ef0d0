"""
The runner's output-step rule is the same on the node's path and on the replay's.

Publish steps, and command steps on request: advance_to / emit_current and advance_states /
collect_outputs emit the same set of steps with the same numbers, bit for bit.
"""
from __future__ import annotations

from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.runner import Runner
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.io.errors import RecordingError
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import CASE_A, shipped
from hydroelastic_ros.io.recording.metadata import parse_run_metadata, run_metadata
import numpy as np
import pytest

CFG = {'gravity_mps2': 0.0, 'command_timeout_s': 0.03, 'max_force_n': 1e4}
DT = 1_000_000
# (receipt time ns, frame, wrench): off the publish grid, on it, two for one step, a rejected
# one, one at an exact boundary, and a gap longer than the command timeout
CMDS = [(2_300_000, '', [10.0, 0, 50.0, 0, 0, 0]),
        (8_000_000, '', [0, 5.0, 0, 0, 1.0, 0]),
        (13_100_000, '', [1.0, 0, 0, 0, 0, 0]),
        (13_900_000, '', [0, 0, -40.0, 0, 0, 0]),
        (17_500_000, 'world', [0, 0, 999.0, 0, 0, 0]),
        (21_000_000, '', [0, 0, 0, 3.0, 0, 0]),
        (90_000_500, '', [0, 0, 7.0, 0, 0, 0])]
K_END = 120


@pytest.fixture(scope='module')
def basis():
    return load_basis(shipped(CASE_A))


def node_path(basis, publish_on_command):
    """As the live node: commands submitted when received, stepping between receipts."""
    r = Runner(Stepper(basis, validate(CFG)), t0_ns=0, publish_on_command=publish_on_command)
    seen = {}

    def cb(k, t_ns, out):
        assert k not in seen, f'step {k} emitted twice'
        seen[k] = np.concatenate([out.p, out.q, out.nu, out.eta, out.eta_dot,
                                  out.generalized_force, out.tip_deflection])
    log = []
    for t, frame, w in CMDS:
        r.advance_to(r.steps_due(t), cb)
        r.emit_current(cb)
        applied = r.submit(frame, w, r.effect_time(t))
        log.append((applied.t_ns, frame, w))       # what the node records as log time
    r.advance_to(K_END, cb)
    r.emit_current(cb)
    return seen, log


def replay_path(basis, log, publish_on_command):
    """As hydroelastic_replay: commands by their recorded log time."""
    r = Runner(Stepper(basis, validate(CFG)), t0_ns=0, publish_on_command=publish_on_command)
    stretches, single = [], {}
    for t, frame, w in log:
        stretches += r.advance_states(r.step_at_or_after(t))
        r.submit(frame, w, t)
    stretches += r.advance_states(K_END)

    def cb(k, t_ns, out):
        single[k] = np.concatenate([out.p, out.q, out.nu, out.eta, out.eta_dot,
                                    out.generalized_force, out.tip_deflection])
    r.emit_current(cb)
    c = r.collect_outputs(stretches)
    rows = np.hstack([c.p, c.q, c.nu, c.eta, c.eta_dot, c.generalized_force,
                      c.tip_deflection])
    got = {int(k): row for k, row in zip(c.steps, rows)}
    assert len(got) == len(c.steps), 'a step collected twice'
    got.update(single)
    return got


@pytest.mark.parametrize('poc', [False, True])
def test_node_and_replay_paths_emit_the_same_steps_bit_for_bit(basis, poc):
    live, log = node_path(basis, poc)
    replayed = replay_path(basis, log, poc)
    assert sorted(live) == sorted(replayed)
    for k in live:
        np.testing.assert_array_equal(live[k], replayed[k], err_msg=f'step {k}')
    grid = set(range(0, K_END + 1, 4))
    extra = sorted(set(live) - grid)
    if poc:
        # the steps at which the accepted commands took effect (the rejected one has none;
        # the one received at t_8 after step 8 was emitted takes effect at step 9)
        assert extra == [3, 9, 14, 21, 91]
    else:
        assert extra == [] and set(live) == grid


def test_command_step_output_carries_the_new_command(basis):
    live, _ = node_path(basis, True)
    live_off, _ = node_path(basis, False)
    st = Stepper(basis, validate(CFG))
    k = st.n_modes
    gen = live[3][13 + 2 * k:13 + 3 * k]
    want = st.generalized_force(np.array([0, 0, 0, 1.0]), np.array(CMDS[0][2]))
    np.testing.assert_allclose(gen, want, rtol=1e-12, atol=1e-9)
    # the extra outputs do not change the states of the publish steps
    for k_ in live_off:
        np.testing.assert_array_equal(live[k_], live_off[k_])


def test_next_output_step_and_effect_time(basis):
    r = Runner(Stepper(basis, validate(CFG)), t0_ns=0, publish_on_command=True)
    assert r.next_output_step() == 0
    r.emit_current(lambda *a: None)
    assert r.next_output_step() == 4
    r.submit('', [1.0, 0, 0, 0, 0, 0], 1_500_000)       # takes effect at step 2
    assert r.next_output_step() == 2
    r.advance_to(2, lambda *a: None)
    assert r.emit_current(lambda *a: None) and r.emitted_step == 2
    # a command stamped at or before the emitted step 2 takes effect just after it
    assert r.effect_time(1_800_000) == 2 * DT + 1
    assert r.step_at_or_after(r.effect_time(1_800_000)) == 3
    assert r.effect_time(2_500_000) == 2_500_000
    off = Runner(Stepper(basis, validate(CFG)), t0_ns=0)
    off.submit('', [1.0, 0, 0, 0, 0, 0], 1_500_000)
    assert off.next_output_step() == 0 and not off.is_output_step(2)


def test_rule_recorded_in_metadata():
    def rule(meta):
        return parse_run_metadata(meta, 'rec').publish_on_command
    common = dict(t0_ns=0, source='x', basis_file='b', basis_sha256='0' * 64, parameters={})
    assert rule(run_metadata(**common, publish_on_command=True))
    assert not rule(run_metadata(**common))
    assert not rule({'t0_ns': '0'})                  # older recordings: publish steps only
    with pytest.raises(RecordingError, match='publish_on_command'):
        rule({'publish_on_command': 'yes please'})

"""
The node's lookahead (ros/lookahead.py) publishes what the per-tick path publishes, bit for bit.

No DDS here: the two paths of ``hydroelastic_node`` are driven by hand on one command
schedule, with commands between output steps, on the grid, clamped, rejected, and one that
arrives after its step's output was published. The per-tick path steps to each command and
emits one output at a time (``--tick publish``); the lookahead computes batches ahead, hands
out the entries due, and rewinds at each command (from the marks and from the base).
"""
from hydroelastic_ros.core.exit_stepper import make_runner
from hydroelastic_ros.core.runner import state_is_finite
from hydroelastic_ros.core.stepper import Stepper
from hydroelastic_ros.io.cdr_fast import output_encoder
from hydroelastic_ros.io.exit_topics import load_model
from hydroelastic_ros.io.params import load_params
from hydroelastic_ros.io.paths import default_basis_path
from hydroelastic_ros.io.structural_topics import StructuralTopics
from hydroelastic_ros.ros.lookahead import Lookahead
import numpy as np
import pytest

T0 = 1_000_000_000


@pytest.fixture(scope='module')
def stepper():
    st = Stepper(load_model(str(default_basis_path())), load_params(None))
    return st


def schedule():
    """(receipt time ns, frame, wrench): irregular, clamped, rejected, on and off the grid."""
    rng = np.random.default_rng(7)
    t, out = T0, []
    for i in range(40):
        t += int(rng.integers(3_000_000, 60_000_000))
        w = list(rng.normal(0.0, 300.0, 6))
        frame = 'base_link'
        if i == 5:
            w[0] = float('nan')           # rejected: the held command stays
        if i == 9:
            frame = 'world'               # rejected: wrong frame
        if i == 13:
            w[2] = 1e9                    # clamped
        if i in (20, 21):
            t = (t // 4_000_000) * 4_000_000   # exactly on a publish step
        out.append((t, frame, w))
    return out


def encode(enc, k, t_ns, out):
    return (k, t_ns, tuple(sorted(enc.encode(t_ns, out).items())))


def per_tick(stepper, cmds, t_end, late=(), poc=True):
    """Run the --tick publish path: (step, stamp, {topic: bytes}) of every output."""
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    r = make_runner(stepper, t0_ns=T0, publish_on_command=poc)
    got = []

    def emit(k, t_ns, out):
        got.append(encode(enc, k, t_ns, out))
    for j, (now, frame, w) in enumerate(cmds):
        tick = now + (1_000_000 if j in late else 0)
        # the ticks before the command's receipt published every output before it
        r.advance_to(r.step_at_or_after(now) - 1, emit)
        r.emit_current(emit)
        # the tick that takes it: the command first, then every step due
        applied = r.submit(frame, w, r.effect_time(now))
        k = r.steps_due(tick)
        if applied.wrench is not None and poc:
            k = max(k, applied.step)
        r.advance_to(k, emit)
        r.emit_current(emit)
    r.advance_to(r.steps_due(t_end), emit)
    r.emit_current(emit)
    return got


def ahead(stepper, cmds, t_end, n_outputs, mark_outputs, late=(), poc=True):
    """Run the --tick ahead path on the same schedule (``late``: taken 1 ms late)."""
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    st = StructuralTopics(stepper, world=cfg.world_frame, body=cfg.body_frame)
    r = make_runner(stepper, t0_ns=T0, publish_on_command=poc)
    ah = Lookahead(r, enc, st, None, n_outputs=n_outputs, mark_outputs=mark_outputs)
    got = []

    def emit(k, t_ns, out):
        got.append(encode(enc, k, t_ns, out))

    def hand_out(k_limit):
        while True:
            if not ah.queue:
                ah.fill()
            for k, t_ns, batch, i in ah.pop_due(k_limit):
                got.append((k, t_ns, tuple(sorted(
                    (name, arr[i].tobytes()) for name, arr in batch.outputs.items()))))
            if ah.queue:
                return
    for j, (now, frame, w) in enumerate(cmds):
        tick = now + (1_000_000 if j in late else 0)
        hand_out(r.step_at_or_after(now) - 1)
        ah.rewind()
        applied = ah.submit(frame, w, r.effect_time(now))
        if applied.wrench is not None and poc:
            r.advance_to(max(r.steps_due(tick), applied.step), emit)
            r.emit_current(emit)
            ah.caught_up()
        hand_out(r.steps_due(tick))
    hand_out(r.steps_due(t_end))
    return got


@pytest.mark.parametrize('n_outputs, mark_outputs, poc', [
    (16, 4, True), (3, 1, True), (7, 50, True), (16, 4, False), (5, 2, False)])
def test_lookahead_publishes_the_per_tick_outputs_bit_for_bit(stepper, n_outputs,
                                                              mark_outputs, poc):
    # publish_on_command off: a command waits in the runner for its step while entries are
    # computed, so rewinds submit it again
    cmds = schedule()
    t_end = cmds[-1][0] + 100_000_000
    late = {3, 17, 30}
    ref = per_tick(stepper, cmds, t_end, late, poc)
    got = ahead(stepper, cmds, t_end, n_outputs, mark_outputs, late, poc)
    assert len(ref) > 300
    n = min(len(ref), len(got))
    assert n >= len(ref) - 25          # the last batch may end short of the reference
    for a, b in zip(ref[:n], got[:n]):
        assert a == b, (a[:2], b[:2])


def test_state_at_is_the_runners_state(stepper):
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    st = StructuralTopics(stepper, world=cfg.world_frame, body=cfg.body_frame)
    r = make_runner(stepper, t0_ns=T0, publish_on_command=True)
    ah = Lookahead(r, enc, st, None)
    r.submit('base_link', [50.0, 0.0, 200.0, 0.0, 5.0, 0.0], T0)
    ah.fill()
    k0 = next(iter(ah.pop_due(ah.queue[2][0])))[0]
    for e in ah.pop_due(ah.queue[0][0] - 1):
        pass
    k0 = ah.published_step
    k1 = ah.queue[0][0]
    states = {k: ah.state_at(k) for k in range(k0 + 1, k1 + 1)}
    assert all(s is not None and state_is_finite(s) for s in states.values())
    assert ah.state_at(k0) is None and ah.state_at(k1 + 1) is None
    for k, s in states.items():
        ah.rewind()
        r.advance_to(k)
        ref = r.state
        for a, b in zip((s.p, s.q, s.nu, s.eta, s.eta_dot),
                        (ref.p, ref.q, ref.nu, ref.eta, ref.eta_dot)):
            assert np.array_equal(a, b)            # bit for bit
        ah.rewind()
        ah.fill()
        for e in ah.pop_due(k0):
            pass


def test_bad_sizes_are_refused(stepper):
    r = make_runner(stepper, t0_ns=T0)
    with pytest.raises(ValueError, match='n_outputs'):
        Lookahead(r, None, None, n_outputs=0)


def test_rewind_submits_again_the_commands_since_the_base(stepper):
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    st = StructuralTopics(stepper, world=cfg.world_frame, body=cfg.body_frame)
    r = make_runner(stepper, t0_ns=T0, publish_on_command=False)
    ah = Lookahead(r, enc, st, None)
    ah.fill()
    for e in ah.pop_due(ah.queue[2][0]):
        pass
    k_pub = ah.published_step
    ah.rewind()
    t_cmd = r.t_of(k_pub + 6)
    ah.submit('base_link', [0.0, 300.0, 0.0, 0.0, 0.0, 40.0], t_cmd)
    ah.rewind()                   # before any batch: from the base, the command again
    assert ah.since_base == [] and r.state.step == k_pub + 1
    ah.fill()
    got = [(k, batch.outputs['modal_state'][i].tobytes()) for k, _, batch, i in ah.queue]
    ref_r = make_runner(stepper, t0_ns=T0, publish_on_command=False)
    ref = []
    ref_r.advance_to(k_pub + 1)
    ref_r.submit('base_link', [0.0, 300.0, 0.0, 0.0, 0.0, 40.0], t_cmd)
    ref_r.advance_to(got[-1][0], lambda k, t, out: ref.append(
        (k, enc.encode(t, out)['modal_state'])))
    ref_r.emit_current(lambda k, t, out: ref.append((k, enc.encode(t, out)['modal_state'])))
    ref = [x for x in ref if x[0] > k_pub]
    assert got == ref and len(got) == 16

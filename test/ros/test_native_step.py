"""
The native loop (ros/native_step.py, ``gen_*`` in _native_loop.c) publishes the Python bytes.

No DDS here: a dry native stepper keeps what it would publish. From the same state and held
wrench, its messages of every output topic are the bytes the node's per-tick path encodes
at each publish step, its state after a stop is the runner's bit for bit, and a stop, a new
wrench and a restart continue the same run. It stops by itself before the step limit, and
on a non-finite state, which it does not publish.
"""
from dataclasses import replace
import time

from hydroelastic_ros.core.dynamics.runner import Runner
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.io.encoding.cdr_fast import output_encoder
from hydroelastic_ros.io.encoding.exit_topics import load_model
from hydroelastic_ros.io.encoding.messages import OUTPUTS
from hydroelastic_ros.io.encoding.structural_msgs import TfEncoder
from hydroelastic_ros.io.files.params import load_params
from hydroelastic_ros.io.files.paths import default_basis_path
from hydroelastic_ros.ros.native_step import NativeStepper
import numpy as np
import pytest

T0 = 1_000_000_000
NAMES = tuple(o.name for o in OUTPUTS)


@pytest.fixture(scope='module')
def stepper():
    cfg = replace(load_params(None), command_timeout_s=100.0)
    return Stepper(load_model(str(default_basis_path())), cfg)


def wait_idle(gen, timeout=20.0):
    end = time.monotonic() + timeout
    while not gen.status()['idle']:
        assert time.monotonic() < end, 'the native stepper never reached its limit'
        time.sleep(0.01)


def test_native_steps_publish_the_python_bytes_and_hand_back_the_state(stepper):
    """Every output topic and /tf (TfEncoder.native_plan): the Python encoders' bytes."""
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    tf = TfEncoder(cfg.world_frame, cfg.body_frame)
    plan = enc.native_plan(NAMES) + [tf.native_plan()]
    assert [p[0] for p in plan] == list(NAMES) + ['/tf']
    r = Runner(stepper, t0_ns=T0)
    expected = []

    def emit(k, t_ns, out):
        data = enc.encode(t_ns, out)
        expected.append((k, b''.join(data[n] for n in NAMES) + tf.encode(t_ns, out.p, out.q)))

    gen = NativeStepper(stepper, dry=True)
    rng = np.random.default_rng(2)
    try:
        for limit in (402, 650, 1001):       # off the publish grid: a part stretch first
            r.submit(cfg.body_frame, rng.normal(0.0, 400.0, 6), r.t_of(r.state.step))
            r.emit_current(emit)
            state0, w = r.state, r.current_wrench()
            gen.arm(state0, w, t0_ns=T0, dt_ns=r.dt_ns, spp=r.spp, k_limit=limit,
                    limits=r.divergence_limits(), plan=plan, pubs=[0] * len(plan), fast=True)
            wait_idle(gen)
            last, at, bad = gen.stop()
            assert not bad and last == at == (limit - 1) // r.spp * r.spp
            # the Python path over the same steps
            expected.clear()
            r.advance_to(last, emit)
            r.emit_current(emit)
            assert expected[0][0] > state0.step and expected[-1][0] == last
            assert gen.capture() == b''.join(b for _, b in expected)
            steps, walls, rows = gen.drain()
            assert steps.tolist() == [k for k, _ in expected] and (walls > 0).all()
            # the state reached: the runner's at that step, bit for bit; it carries on
            s = gen.state(last)
            for f in ('p', 'q', 'nu', 'eta', 'eta_dot'):
                assert np.array_equal(getattr(s, f), getattr(r.state, f)), f
            assert np.array_equal(rows[-1, :13 + 2 * stepper.n_modes],
                                  np.concatenate([s.p, s.q, s.nu, s.eta, s.eta_dot]))
            out = stepper.outputs(r.state, r.current_wrench())
            assert np.array_equal(rows[-1, 13 + 2 * stepper.n_modes:],
                                  np.concatenate([out.generalized_force, out.tip_deflection]))
            r.state = s
            r.advance_to(limit)                  # the Python thread takes the limit step
    finally:
        gen.close()


def test_a_non_finite_state_is_not_published(stepper):
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    r = Runner(stepper, t0_ns=T0)
    st = replace(r.state, nu=np.array([np.nan, 0, 0, 0, 0, 0]))
    gen = NativeStepper(stepper, dry=True)
    try:
        gen.arm(st, np.zeros(6), t0_ns=T0, dt_ns=r.dt_ns, spp=r.spp, k_limit=None,
                limits=r.divergence_limits(), plan=enc.native_plan(('modal_state',)),
                pubs=[0], fast=True)
        wait_idle(gen)
        assert gen.stop() == (0, r.spp, True)     # stepped to the first publish step
        assert gen.capture() == b'' and gen.drain()[0].size == 0
        assert not np.isfinite(gen.state(r.spp).nu).all()
    finally:
        gen.close()


def test_a_diverged_state_stops_it_where_the_runner_resets(stepper):
    """
    A finite state beyond the runner's divergence bounds stops the thread, unpublished.

    The demo vehicle's clamped roll torque (80.5 kN m) drives the integration unstable: the
    thread stops at the publish step where Runner's bounds reset, with a finite state there
    (the finiteness test alone would publish it). The Python thread then adopts that state
    and resets at that step (emit_current), as a run of the runner alone does (the replay):
    the same events, then the same outputs. (The comparisons themselves, at the bounds'
    last bits: test/core/dynamics/test_fast_stepper.py.)
    """
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    plan = enc.native_plan(NAMES)

    def start():
        r = Runner(stepper, t0_ns=T0)
        r.submit(cfg.body_frame, np.array([0.0, 0.0, 0.0, 1e5, 0.0, 0.0]), T0)
        return r

    expected = []

    def emit(k, t_ns, out):
        data = enc.encode(t_ns, out)
        expected.append((k, b''.join(data[n] for n in NAMES)))

    ref = start()                        # the runner alone: the replay's policy
    ref.advance_to(4000, emit)
    assert ref.nonfinite_resets >= 1
    k_bad = (ref.events[0].t_ns - T0) // ref.dt_ns
    assert k_bad > ref.spp              # (188: after 46 steps published)
    before = [e for e in expected if e[0] < k_bad]
    r = start()
    r.emit_current(emit)                 # the thread steps from an emitted step
    gen = NativeStepper(stepper, dry=True)
    try:
        gen.arm(r.state, r.current_wrench(), t0_ns=T0, dt_ns=r.dt_ns, spp=r.spp,
                k_limit=None, limits=r.divergence_limits(), plan=plan,
                pubs=[0] * len(plan), fast=True)
        wait_idle(gen)
        last, at, bad = gen.stop()
        assert bad and at == k_bad and last == k_bad - r.spp
        s = gen.state(at)
        assert all(np.isfinite(getattr(s, f)).all() for f in ('p', 'q', 'nu', 'eta', 'eta_dot'))
        assert ref.diverged(s)
        # what it published: the runner's output steps before the reset, bit for bit
        published = gen.capture()
        assert gen.drain()[0].tolist() == [k for k, _ in before if k > r.state.step]
        assert published == b''.join(b for k, b in before if k > r.state.step)
        # the Python thread takes over: the reset at the same step, then the same outputs
        expected.clear()
        r.adopt(s, last)
        r.advance_to(4000, emit)
        assert r.events and list(r.events) == list(ref.events)[:len(r.events)]
        assert r.nonfinite_resets == ref.nonfinite_resets
        for f in ('p', 'q', 'nu', 'eta', 'eta_dot'):
            assert np.array_equal(getattr(r.state, f), getattr(ref.state, f)), f
    finally:
        gen.close()


def test_arm_refusals_and_close(stepper):
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    plan = enc.native_plan(('modal_state',))
    r = Runner(stepper, t0_ns=T0)
    gen = NativeStepper(stepper, dry=True)
    kw = dict(t0_ns=T0, dt_ns=r.dt_ns, spp=r.spp, k_limit=None,
              limits=r.divergence_limits(), plan=plan, pubs=[0])
    gen.arm(r.state, np.zeros(6), **kw)           # real time: nothing due for a while
    with pytest.raises(RuntimeError, match='already running'):
        gen.arm(r.state, np.zeros(6), **kw)
    gen.stop()
    bad = [(plan[0][0], plan[0][1], plan[0][2], plan[0][3], [(len(plan[0][1]), 0, 1)])]
    with pytest.raises(RuntimeError, match='refused'):
        gen.arm(r.state, np.zeros(6), **{**kw, 'plan': bad})
    gen.close()
    gen.close()
    gen.wake()                                    # closed: nothing to wake, no NULL into C
    assert gen.drain()[0].size == 0 and gen.taken() == [] and gen.forwarded() == []
    for call in (gen.stop, gen.status, lambda: gen.wait(0),
                 lambda: gen.arm(r.state, np.zeros(6), **kw)):
        with pytest.raises(RuntimeError, match='closed'):
            call()


def wrench_cdr(frame_id, w) -> bytes:
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import serialize_message
    m = WrenchStamped()
    m.header.frame_id = frame_id
    f, t = m.wrench.force, m.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = (float(v) for v in w)
    return serialize_message(m)


@pytest.mark.parametrize('via', ['command', 'intake'])
@pytest.mark.parametrize('publish', [True, False])
def test_a_command_takes_effect_as_on_the_python_path_and_its_timeout_stops_it(stepper,
                                                                               publish, via):
    """
    A command handed to the running thread: its step and bytes are the per-tick path's.

    With ``publish`` (publish_on_command) its step is published at once, else it shows from
    the next publish step; the thread stops before the publish step at or past its
    timeout, whose step is the runner's own (the same float test, in C). ``intake``: the
    serialized message offered as the thread's own subscription does, logged with its step.
    """
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    plan = enc.native_plan(NAMES)
    t0 = time.time_ns() - 10_000_000
    r = Runner(stepper, t0_ns=t0, publish_on_command=publish)
    r.set_command_limits(command_timeout_s=0.0317)
    expected = []

    def emit(k, t_ns, out):
        data = enc.encode(t_ns, out)
        expected.append((k, b''.join(data[n] for n in NAMES)))

    r.emit_current(emit)
    gen = NativeStepper(stepper, dry=True)
    try:
        gen.arm(r.state, r.current_wrench(), t0_ns=t0, dt_ns=r.dt_ns, spp=r.spp,
                k_limit=None, limits=r.divergence_limits(), plan=plan,
                pubs=[0] * len(plan))
        time.sleep(0.05)                         # the thread publishes on real time
        w = np.array([120.0, -40.0, 300.0, 2.0, -15.0, 7.0])
        if via == 'command':
            got = gen.command(time.time_ns(), w, publish, r.policy.command_timeout_s)
        else:
            pol = r.policy
            assert gen.policy(pol.body_frame, pol.max_force_n, pol.max_torque_nm,
                              pol.command_timeout_s, publish)
            raw = wrench_cdr(cfg.body_frame, w)
            gen.offer(raw, time.time_ns())
            (raw2, _, k, k_pub, clamped, w2), = gen.taken()
            assert raw2 == raw and clamped == 0 and w2 == w.tolist()
            assert gen.forwarded() == [] and gen.status()['taken'] == 1
            got = k, k_pub
        assert got is not None
        k, k_pub = got
        assert k > k_pub and k_pub % r.spp == 0
        k_to = r.timeout_step_after((k * r.dt_ns) * 1e-9)
        wait_idle(gen)
        assert gen.status()['k_limit'] == k_to
        last, at, bad = gen.stop()
        assert not bad and last == at == (k_to - 1) // r.spp * r.spp
        # the per-tick path with the same command at the same step
        r.submit(cfg.body_frame, w, r.t_of(k))
        r.advance_to(last, emit)
        r.emit_current(emit)
        steps = [e[0] for e in expected[1:]]
        assert (k in steps) == (publish or k % r.spp == 0)
        assert gen.capture() == b''.join(b for _, b in expected[1:])
        assert gen.drain()[0].tolist() == steps
        s = gen.state(last)
        for f in ('p', 'q', 'nu', 'eta', 'eta_dot'):
            assert np.array_equal(getattr(s, f), getattr(r.state, f)), f
    finally:
        gen.close()


def test_the_timeout_step_in_c_is_the_runners(stepper):
    """The thread's step limit after a command: Runner.timeout_step_after, for many cases."""
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    rng = np.random.default_rng(4)
    gen = NativeStepper(stepper, dry=True)
    try:
        for timeout in [0.0, 1e-3, 0.0317, 0.5, 0.123456789, 2.5] + list(rng.uniform(0, 3, 6)):
            t0 = time.time_ns() - int(rng.integers(0, 10 ** 10))
            r = Runner(stepper, t0_ns=t0)
            r.set_command_limits(command_timeout_s=float(timeout))
            gen.arm(r.state, np.zeros(6), t0_ns=t0, dt_ns=r.dt_ns, spp=r.spp, k_limit=None,
                    limits=r.divergence_limits(), plan=enc.native_plan(('modal_state',)),
                    pubs=[0], fast=False)
            got = gen.command(time.time_ns() + 10 ** 9, np.ones(6), False, timeout)
            assert got is not None
            assert gen.status()['k_limit'] == r.timeout_step_after((got[0] * r.dt_ns) * 1e-9)
            gen.stop()
            gen.drain()                 # the rows of its catching up: the ring stays free
            gen.capture()
    finally:
        gen.close()


def test_the_intake_takes_what_the_policy_accepts_and_passes_on_the_rest(stepper):
    """
    The thread takes a command the policy accepts or clamps, with its wrench bit for bit.

    CommandPolicy.classify decides the same for every case: a wrong frame, a NaN, an Inf, a
    clamped force or torque, an empty frame. A message it cannot decode as the Python path
    does (truncated, big-endian, a trailing byte) goes to the Python thread, and so does
    every message without a policy set; a message passed on while it steps stops it
    (the Python thread takes over) and wakes :meth:`NativeStepper.wait`.
    """
    from hydroelastic_ros.core.dynamics.commands import CommandPolicy
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    pol = CommandPolicy(max_force_n=1000.0, max_torque_nm=50.0, body_frame='hull_x',
                        command_timeout_s=5.0)
    ok = wrench_cdr('hull_x', [1, 2, 3, 4, 5, 6])
    cases = [('hull_x', [1, 2, 3, 4, 5, 6]), ('', [-7, 0, 1e3, -50, 50, 0]),
             ('hull_x', [1000.5, -3e9, 0, 0, 0, 0]), ('hull_x', [0, 0, 0, 51, -50, 1e300]),
             ('hull_y', [1, 2, 3, 4, 5, 6]), ('hull_', [0] * 6), ('hull_xx', [0] * 6),
             ('hull_x', [float('nan'), 0, 0, 0, 0, 0]), ('hull_x', [0, 0, 0, 0, 0, -np.inf]),
             ('base_link', [0] * 6)]
    raws = [wrench_cdr(f, w) for f, w in cases]
    raws += [ok[:-1], ok + b'\0', b'\x00\x00' + ok[2:], ok[:20]]    # not decoded in C
    expect = [pol.classify(f, w) for f, w in cases] + [('malformed', None)] * 4
    gen = NativeStepper(stepper, dry=True)
    try:
        t0 = time.time_ns()
        r = Runner(stepper, t0_ns=t0)
        assert gen.wait(0) == 0                   # nothing to report: at once
        gen.offer(ok, time.time_ns())             # no policy yet: passed on
        assert [m[0] for m in gen.forwarded()] == [ok]
        assert gen.policy(pol.body_frame, pol.max_force_n, pol.max_torque_nm,
                          pol.command_timeout_s, True)
        for raw, (status, w) in zip(raws, expect):
            gen.arm(r.state, np.zeros(6), t0_ns=t0, dt_ns=r.dt_ns, spp=r.spp, k_limit=None,
                    limits=r.divergence_limits(), plan=enc.native_plan(('modal_state',)),
                    pubs=[0])
            t = time.time_ns()
            gen.offer(raw, t)
            taken, fwd = gen.taken(), gen.forwarded()
            if w is None:
                assert taken == [] and fwd == [(raw, t)], status
                assert gen.status()['idle'] == 1     # it stopped for the Python thread
                assert gen.wait(None) & 6 == 4       # woken: stopped (the messages taken)
            else:
                assert fwd == [] and len(taken) == 1, status
                assert taken[0][4] == (status == 'clamped')
                assert np.array_equal(taken[0][5], w), status
            gen.stop()
            gen.drain()
            gen.capture()
        gen.wake()
        assert gen.wait(None) == 1                # a wake-up before the wait is kept
        until = time.time_ns() + 20_000_000
        assert gen.wait(until) == 0 and time.time_ns() >= until
        assert not gen.policy('x' * 300, 1.0, 1.0, 1.0, True)    # too long: takes none
        assert gen.status()['intake'] == 0 and not gen.intake(0, 0, 0)   # dry: no rcl
    finally:
        gen.close()

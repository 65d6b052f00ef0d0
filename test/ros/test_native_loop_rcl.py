"""
The native loop's contract with rcl and rclpy (ros/native_step.py open_native_loop).

The rcl entities the C thread uses are held through rclpy's in-use guard until the loop is
closed: ``destroy_publisher`` and ``destroy_node`` while it is open return at once, the thread
keeps publishing on a valid publisher with no failed publish, Python's own use of the entity
is refused (``InvalidHandle``), and rclpy destroys it when the loop closes (its address reads
0 then). A library built for another layout, or an rclpy without the private API the opening
uses, is a reason and no loop; nothing stays held.
"""
from dataclasses import replace
import random
import time
import types

from hydroelastic_ros.core.dynamics.block_layout import layout_values
from hydroelastic_ros.core.dynamics.runner import Runner
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.io.encoding.cdr_fast import output_encoder
from hydroelastic_ros.io.encoding.exit_topics import load_model
from hydroelastic_ros.io.files.params import load_params
from hydroelastic_ros.io.files.paths import default_basis_path
from hydroelastic_ros.ros import native_step
import numpy as np
import pytest

pytestmark = pytest.mark.ros
T0 = 1_000_000_000


@pytest.fixture(scope='module')
def stepper():
    cfg = replace(load_params(None), command_timeout_s=100.0)
    return Stepper(load_model(str(default_basis_path())), cfg)


@pytest.fixture
def node():
    import rclpy
    from rclpy.node import Node
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=random.SystemRandom().randint(101, 200),
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    n = Node('native_loop_guard', context=ctx)
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def modal_publisher(node):
    from sensor_msgs.msg import JointState
    return node.create_publisher(JointState, 'modal_state', 10)


def run_to_limit(gen, stepper, limit):
    """Arm on the held publishers, step without sleeping to ``limit``; the rows published."""
    cfg = stepper.config
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    r = Runner(stepper, t0_ns=T0)
    gen.arm(r.state, np.zeros(6), t0_ns=T0, dt_ns=r.dt_ns, spp=r.spp, k_limit=limit,
            limits=r.divergence_limits(), plan=enc.native_plan(('modal_state',)), fast=True)
    assert gen.wait(None) & 4 == 4            # it stopped by itself, before the limit
    gen.stop()
    steps = gen.drain()[0]
    assert steps.tolist() == list(range(r.spp, limit, r.spp))
    return steps


def test_destroy_publisher_while_open_waits_for_close(node, stepper):
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from sensor_msgs.msg import JointState
    pub = modal_publisher(node)
    gen, why = native_step.open_native_loop(node, stepper, {'modal_state': pub}, intake=False)
    assert gen is not None, why
    try:
        addr = pub.handle.pointer
        assert gen.publishers == {'modal_state': addr}
        assert node.destroy_publisher(pub) is True     # returns at once
        assert pub.handle.pointer == addr              # not destroyed: held
        with pytest.raises(_rclpy.InvalidHandle):
            pub.publish(JointState())                  # Python's use is refused
        run_to_limit(gen, stepper, 1000)               # the thread's use is not
        assert gen.status()['errors'] == 0
    finally:
        gen.close()
    assert pub.handle.pointer == 0                     # destroyed when released
    gen.close()                                        # idempotent


def test_destroy_node_while_open_waits_for_close(node, stepper):
    pub = modal_publisher(node)
    gen, why = native_step.open_native_loop(node, stepper, {'modal_state': pub})
    assert gen is not None, why
    assert gen.intake_on, gen.intake_reason
    handle = node.handle
    try:
        node.destroy_node()
        assert handle.pointer != 0 and pub.handle.pointer != 0
        run_to_limit(gen, stepper, 600)
        st = gen.status()
        assert st['errors'] == 0 and st['intake'] == 1
    finally:
        gen.close()
    assert handle.pointer == 0 and pub.handle.pointer == 0


def test_the_intake_takes_messages_through_rcl(node, stepper):
    """Without a policy every message goes to the Python thread: received through rcl_take."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import serialize_message
    gen, why = native_step.open_native_loop(node, stepper, {})
    assert gen is not None and gen.intake_on, why + gen.intake_reason
    sender = node.create_publisher(WrenchStamped, 'cmd_wrench', 10)
    msg = WrenchStamped()
    msg.wrench.force.x = 12.5
    try:
        got = []
        deadline = time.monotonic() + 20.0
        while not got and time.monotonic() < deadline:    # discovery may drop the first
            sender.publish(msg)
            gen.wait(time.time_ns() + 100_000_000)
            got = gen.forwarded()
        assert got and got[0][0] == serialize_message(msg)
        assert gen.status()['intake_errors'] == 0
    finally:
        gen.close()


def test_a_library_of_another_layout_is_refused_and_nothing_is_held(
        node, stepper, monkeypatch):
    values = layout_values()
    at = next(i for i, v in enumerate(values) if v[0] == 'sizeof(hydro_arm_args)')
    wrong = values[:at] + [(values[at][0], values[at][1], values[at][2] + 8)] + values[at + 1:]
    check = native_step.check_layout
    monkeypatch.setattr(native_step, 'check_layout',
                        lambda lib, symbol: check(lib, wrong, symbol=symbol))
    monkeypatch.setattr(native_step, '_lib', None)
    monkeypatch.setattr(native_step, '_lib_error', None)
    pub = modal_publisher(node)
    gen, why = native_step.open_native_loop(node, stepper, {'modal_state': pub})
    assert gen is None and 'layout mismatch: sizeof(hydro_arm_args)' in why
    assert node.destroy_publisher(pub) and pub.handle.pointer == 0     # not held


class _Handle:
    """A Destroyable-like handle that counts its guard and lacks ``pointer``."""

    def __init__(self):
        self.depth = 0

    def __enter__(self):
        self.depth += 1

    def __exit__(self, *exc):
        self.depth -= 1


def test_without_the_private_api_the_opening_gives_a_reason(node, stepper, monkeypatch):
    fake = types.SimpleNamespace(handle=_Handle())
    gen, why = native_step.open_native_loop(node, stepper, {'modal_state': fake})
    assert gen is None and 'pointer' in why and fake.handle.depth == 0
    # an rclpy whose extension lacks the subscription type: the loop opens, the intake not
    import rclpy.impl.implementation_singleton as singleton
    monkeypatch.setattr(singleton, 'rclpy_implementation', types.SimpleNamespace())
    gen, why = native_step.open_native_loop(node, stepper, {})
    assert gen is not None, why
    try:
        assert not gen.intake_on and 'Subscription' in gen.intake_reason
        assert gen.status()['intake'] == 0
    finally:
        gen.close()

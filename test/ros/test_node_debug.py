"""The node's ~/debug/<term> wrenches: one per load term, off by default, equal to the core."""
from hydroelastic_ros.core.loads.vehicle_loads import TERMS
from hydroelastic_ros.ros.testing import running_node
import numpy as np
import pytest

pytestmark = pytest.mark.ros


def test_debug_wrenches_per_load_term(domain_id, node_params):
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile
    p = node_params(debug_wrenches=True, gravity_mps2=9.80665, command_timeout_s=600.0)
    with running_node(p, domain_id=domain_id, namespace='/dbg') as node:
        got = {t: [] for t in TERMS}
        for t in TERMS:
            node.client.create_subscription(
                WrenchStamped, f'/dbg/hydroelastic_node/debug/{t}',
                lambda m, t=t: got[t].append(m), QoSProfile(depth=100))
        node.send([150.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        node.wait_for(lambda: all(len(v) > 0 for v in got.values())
                      and any(m.wrench.force.x == 150.0 for m in got['command']), 20.0,
                      'a message on every debug topic, with the command')
        node.wait_for(lambda: got['drag'] and got['drag'][-1].wrench.force.x < 0.0, 20.0,
                      'axial drag once the vehicle moves')
        last = {t: v[-1] for t, v in got.items()}
        assert all(m.header.frame_id == 'base_link' for m in last.values())
        assert last['command'].wrench.force.x == 150.0
        assert last['gravity'].wrench.force.z < 0.0 < last['buoyancy'].wrench.force.z
        assert last['gravity'].wrench.force.z == pytest.approx(
            -last['buoyancy'].wrench.force.z, rel=1e-6)        # the demo vehicle is trimmed
        assert np.isfinite([last[t].wrench.torque.y for t in TERMS]).all()


def test_no_debug_topics_by_default(domain_id, node_params):
    with running_node(node_params(), domain_id=domain_id, namespace='/nodbg') as node:
        node.wait_for_outputs(5)

        # a graph not discovered yet would pass vacuously: wait until it shows the reset
        # service, which the node creates after its publishers (the debug ones too, when on)
        def topics():
            services = [n for n, _ in node.client.get_service_names_and_types()]
            if '/nodbg/hydroelastic_node/reset' in services:
                return [n for n, _ in node.client.get_topic_names_and_types()]
        names = node.wait_for(topics, 30.0, "the node's reset service in the graph")
        assert '/nodbg/odom' in names
        assert not [n for n in names if n.startswith('/nodbg/hydroelastic_node/debug/')]

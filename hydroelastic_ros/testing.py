"""
Launch-free testing of ``hydroelastic_node`` for users' regression suites.

``from hydroelastic_ros.testing import running_node`` — see
:mod:`hydroelastic_ros.ros.testing` for the documentation and an example::

    with running_node({'basis_file': 'my_auv.npz'}) as node:
        node.send([0.0, 0.0, 500.0, 0.0, 0.0, 0.0])
        node.wait_for_outputs(250, timeout=5.0)
        out = node.outputs()
"""
from .ros.testing import NodeHandle, random_domain_id, running_node  # noqa: F401

__all__ = ['NodeHandle', 'random_domain_id', 'running_node']

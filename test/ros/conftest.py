"""
Fixtures for the launch-free integration tests.

The node runs as a separate process over real DDS on a random ROS domain per test session,
discovery limited to localhost.
"""
import os
import random

import pytest

rclpy = pytest.importorskip('rclpy')

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
SESSION_DOMAIN = random.SystemRandom().randint(1, 100)


@pytest.fixture(scope='session')
def domain_id():
    """One random domain per test run (two nodes side by side share it)."""
    return SESSION_DOMAIN


def _node_params(**kw):
    """
    Return the parameters used by most tests.

    Gravity is off, so that the generalized force (modal_state effort) changes only with the
    command.
    """
    p = {'gravity_mps2': 0.0, 'command_timeout_s': 0.4, 'max_force_n': 1000.0,
         'max_torque_nm': 1000.0}
    p.update(kw)
    return p


@pytest.fixture(scope='session')
def node_params():
    """Give the factory of the common test parameters (keyword overrides on top)."""
    return _node_params

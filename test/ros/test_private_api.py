"""
rclpy's private API is touched in one place: the native loop's opening (ros/native_step.py).

Statically: no other module of ros/ names a handle's ``.pointer``, rclpy's implementation
singleton, its pybind11 module or ``_parameter_overrides``. At run time: with
``--native-publish off`` the node starts and publishes with that opening made to fail and
with an rclpy implementation that lacks the private classes the opening would use.
"""
import ast
from pathlib import Path
import random
import time

import hydroelastic_ros.ros as ros_pkg
import pytest

pytestmark = pytest.mark.ros

PRIVATE_NAMES = {'pointer', '_parameter_overrides', '_rclpy_pybind11',
                 'implementation_singleton', 'rclpy_implementation'}
THE_ONE_PLACE = 'native_step.py'


def _private_uses(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        name = None
        if isinstance(node, ast.Attribute):
            name = node.attr
        elif isinstance(node, ast.Name):
            name = node.id
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            mod = getattr(node, 'module', None) or ''
            names = [a.name for a in node.names] + mod.split('.')
            name = next((n for n in names if n.split('.')[-1] in PRIVATE_NAMES), None)
        if name is not None and name.split('.')[-1] in PRIVATE_NAMES:
            found.append(f'{path.name}:{node.lineno}: {name}')
    return found


def test_only_the_native_loop_opening_touches_private_rclpy_api():
    here = Path(ros_pkg.__file__).parent
    uses = {p.name: _private_uses(p) for p in sorted(here.glob('*.py'))}
    assert uses[THE_ONE_PLACE], 'the opening holds the handles by their .pointer'
    others = [u for name, found in uses.items() if name != THE_ONE_PLACE for u in found]
    assert others == []


def test_python_loop_starts_without_the_private_api(monkeypatch):
    import rclpy
    from rclpy.impl import implementation_singleton
    from rclpy.parameter import Parameter

    from hydroelastic_ros.ros import native_loop, native_step
    from hydroelastic_ros.ros.node import HydroelasticNode

    def refuse(*a, **kw):
        raise AssertionError('the native loop was opened with --native-publish off')

    class Lacking:
        """rclpy's implementation without the classes the native loop's intake uses."""

        def __init__(self, real):
            self._real = real

        def __getattr__(self, name):
            if name in ('Subscription', 'GuardCondition'):
                raise AttributeError(name)
            return getattr(self._real, name)

    monkeypatch.setattr(native_step, 'open_native_loop', refuse)
    monkeypatch.setattr(native_loop, 'open_native_loop', refuse)
    monkeypatch.setattr(implementation_singleton, 'rclpy_implementation',
                        Lacking(implementation_singleton.rclpy_implementation))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=random.SystemRandom().randint(101, 200),
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        node = HydroelasticNode(context=ctx, native_publish='off',
                                parameter_overrides=[Parameter('gravity_mps2', value=0.0)])
        try:
            assert node.native is None and node.loop.kind == 'python'
            t_end = time.monotonic() + 10.0
            while node.publishes < 5 and time.monotonic() < t_end:
                time.sleep(0.001)
            assert node.publishes >= 5
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)

"""
Imports go one way: core never imports rclpy, message packages, yaml or mcap.

io never imports rclpy or message packages.
"""
from __future__ import annotations

import subprocess
import sys

CHECK = """
import sys, pkgutil, importlib
import hydroelastic_ros.{pkg} as p
for m in pkgutil.iter_modules(p.__path__):
    if m.name.startswith('_'):
        continue
    importlib.import_module('hydroelastic_ros.{pkg}.' + m.name)
bad = [n for n in sys.modules if n.split('.')[0] in {banned}]
print(' '.join(sorted(bad)))
"""


def _loaded(pkg, banned):
    code = CHECK.format(pkg=pkg, banned=repr(set(banned)))
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return r.stdout.split()


def test_core_imports_numpy_scipy_only():
    bad = _loaded('core', ['rclpy', 'geometry_msgs', 'sensor_msgs', 'nav_msgs', 'yaml', 'mcap',
                           'mcap_ros2', 'matplotlib'])
    assert bad == []


def test_io_does_not_import_ros():
    assert _loaded('io', ['rclpy', 'geometry_msgs', 'sensor_msgs', 'nav_msgs', 'std_msgs',
                          'diagnostic_msgs']) == []

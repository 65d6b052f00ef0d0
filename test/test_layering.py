"""
Imports go one way: between the package's own layers, and to third-party packages.

Between layers, read statically from every module file (every import, those inside functions
too): ``core`` imports none of ``io``, ``cli``, ``ros``; ``io`` imports neither ``cli`` nor
``ros``; ``cli`` and ``ros`` do not import each other.

To third-party packages, in a fresh interpreter per layer that imports every module of every
subpackage: core never imports rclpy, message packages, yaml or mcap; io never imports rclpy
or message packages.
"""
from __future__ import annotations

import ast
from pathlib import Path
import subprocess
import sys

import hydroelastic_ros

PACKAGE = Path(hydroelastic_ros.__file__).resolve().parent

#: For each layer, the layers it must not import.
FORBIDDEN = {'core': {'io', 'cli', 'ros'}, 'io': {'cli', 'ros'}, 'cli': {'ros'},
             'ros': {'cli'}}

IMPORTERS = {'import_module', '__import__'}


def _module(path: Path, root: Path) -> tuple[str, bool]:
    parts = list(path.relative_to(root.parent).with_suffix('').parts)
    is_package = parts[-1] == '__init__'
    return '.'.join(parts[:-1] if is_package else parts), is_package


def imported_names(source: str, module: str, is_package: bool):
    """Yield (line, absolute name) of everything a module's source imports."""
    package = module.split('.') if is_package else module.split('.')[:-1]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                base = '.'.join(base + ([node.module] if node.module else []))
            else:
                base = node.module or ''
            yield node.lineno, base
            for a in node.names:
                yield node.lineno, base + '.' + a.name
        elif isinstance(node, ast.Call) and node.args \
                and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str) \
                and getattr(node.func, 'attr', getattr(node.func, 'id', None)) in IMPORTERS:
            yield node.lineno, node.args[0].value


def layer_violations(root: Path) -> list[str]:
    """Every import of a module under ``root`` that goes against :data:`FORBIDDEN`."""
    top = root.name
    out = set()
    for path in sorted(root.rglob('*.py')):
        module, is_package = _module(path, root)
        parts = module.split('.')
        if len(parts) < 2 or parts[1] not in FORBIDDEN:
            continue
        for line, name in imported_names(path.read_text(encoding='utf-8'), module,
                                         is_package):
            target = name.split('.')
            if target[0] == top and len(target) > 1 and target[1] in FORBIDDEN[parts[1]]:
                out.add(f'{path.relative_to(root.parent)}:{line}: {parts[1]} imports '
                        f'{target[1]} ({name})')
    return sorted(out)


def test_layers_import_one_way():
    assert layer_violations(PACKAGE) == []


def test_the_layer_check_sees_sideways_upward_and_function_level_imports(tmp_path):
    files = {
        'core/__init__.py': '',
        'core/modal/__init__.py': '',
        'core/modal/beam.py': 'import numpy\n\n\ndef f():\n    from ...io import basis\n',
        'core/dynamics/__init__.py': '',
        'core/dynamics/stepper.py': 'from ..modal.beam import f\n',
        'io/__init__.py': '',
        'io/files/__init__.py': '',
        'io/files/basis.py': ('from ...core.modal.beam import f\n'
                              'from hydroelastic_ros import cli\n'),
        'cli/__init__.py': 'from ..io.files import basis\n',
        'cli/replay.py': 'import hydroelastic_ros.ros.node\n',
        'ros/__init__.py': '',
        'ros/node.py': ('from ..cli import OneLineParser\nimport importlib\n'
                        'importlib.import_module("hydroelastic_ros.cli.replay")\n'),
        '__init__.py': '',
        'testing.py': 'from .ros.node import main\n',
    }
    root = tmp_path / 'hydroelastic_ros'
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    assert layer_violations(root) == [
        'hydroelastic_ros/cli/replay.py:1: cli imports ros (hydroelastic_ros.ros.node)',
        'hydroelastic_ros/core/modal/beam.py:5: core imports io (hydroelastic_ros.io)',
        'hydroelastic_ros/core/modal/beam.py:5: core imports io (hydroelastic_ros.io.basis)',
        'hydroelastic_ros/io/files/basis.py:2: io imports cli (hydroelastic_ros.cli)',
        'hydroelastic_ros/ros/node.py:1: ros imports cli (hydroelastic_ros.cli)',
        'hydroelastic_ros/ros/node.py:1: ros imports cli (hydroelastic_ros.cli.OneLineParser)',
        'hydroelastic_ros/ros/node.py:3: ros imports cli (hydroelastic_ros.cli.replay)',
    ]


CHECK = """
import sys, pkgutil, importlib
import hydroelastic_ros.{pkg} as p
def fail(name):
    raise ImportError('cannot import ' + name)
names = []
for m in pkgutil.walk_packages(p.__path__, p.__name__ + '.', onerror=fail):
    if any(part.startswith('_') for part in m.name.split('.')):
        continue
    importlib.import_module(m.name)
    names.append(m.name)
bad = [n for n in sys.modules if n.split('.')[0] in {banned}]
print(' '.join(sorted(bad)))
print(' '.join(sorted(names)))
"""


def _loaded(pkg, banned):
    code = CHECK.format(pkg=pkg, banned=repr(set(banned)))
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    bad, names = r.stdout.split('\n')[:2]
    on_disk = set()
    for path in (PACKAGE / pkg).rglob('*.py'):
        parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
        if parts[-1] == '__init__':
            parts = parts[:-1]
        if not any(part.startswith('_') for part in parts):
            on_disk.add('.'.join(parts))
    on_disk.discard('hydroelastic_ros.' + pkg)
    assert set(names.split()) == on_disk      # every module of every subpackage was imported
    return bad.split()


def test_core_imports_numpy_scipy_only():
    bad = _loaded('core', ['rclpy', 'geometry_msgs', 'sensor_msgs', 'nav_msgs', 'yaml', 'mcap',
                           'mcap_ros2', 'matplotlib'])
    assert bad == []


def test_io_does_not_import_ros():
    assert _loaded('io', ['rclpy', 'geometry_msgs', 'sensor_msgs', 'nav_msgs', 'std_msgs',
                          'diagnostic_msgs']) == []

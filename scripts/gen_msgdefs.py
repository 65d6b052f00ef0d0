#!/usr/bin/env python3
r"""
Generate ``hydroelastic_ros/io/encoding/msgdefs.py`` from an installed ROS 2 share directory.

For each message type the package records, the generated module holds

* the full ``ros2msg`` schema text exactly as rosbag2's MCAP storage plugin (Jazzy) builds it:
  the root ``.msg`` file, then every dependency once, depth first, each dependency preceded by
  ``"\n" + "=" * 80 + "\nMSG: pkg/Type\n"`` (``MessageDefinitionCache::get_full_text`` in
  ``rosbag2_storage_mcap/src/message_definition_cache.cpp``); dependencies of one definition are
  visited in sorted order (a ``std::set``) and named as written in the ``.msg`` file, or
  ``<package>/<Type>`` for a bare type name;
* the RIHS01 type hash from ``share/<pkg>/msg/<Type>.json``.

The share directory is found from the installed message python packages (walking up from
``<pkg>/__init__.py`` to a prefix holding ``share/<pkg>/msg``), from ``AMENT_PREFIX_PATH``, or
given with ``--share DIR`` (repeatable).  ``--check`` exits 1 if the committed file is stale.

``hydroelastic_ros/io`` must not import ROS packages, hence the generated, committed file.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
from pathlib import Path
import re
import sys

#: Types written by hydroelastic_ros recordings, in a stable order.
TYPES = (
    'geometry_msgs/msg/WrenchStamped',
    'nav_msgs/msg/Odometry',
    'geometry_msgs/msg/PoseStamped',
    'sensor_msgs/msg/JointState',
    'geometry_msgs/msg/Vector3Stamped',
    'diagnostic_msgs/msg/DiagnosticArray',
    'rosgraph_msgs/msg/Clock',
    'visualization_msgs/msg/MarkerArray',
    'tf2_msgs/msg/TFMessage',
    'std_msgs/msg/Float64',
    'std_msgs/msg/Float64MultiArray',
)

#: Definitions the Python wheels lack (tf2_msgs), vendored beside this script; searched
#: after every real share directory.
VENDORED_SHARE = Path(__file__).resolve().parent / 'share'

DELIMITER = '=' * 80

# The regular expressions and primitive list of rosbag2_storage_mcap's message_definition_cache.
_PACKAGE_TYPENAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$')
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8',
    'int16', 'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'})


class MsgDefError(Exception):
    """A message definition could not be found or parsed."""


def _split_name(name: str) -> tuple[str, str, str]:
    m = _PACKAGE_TYPENAME.match(name)
    if m is None:
        raise MsgDefError(f'message type name {name!r} is not of the form pkg/Type or '
                          'pkg/msg/Type')
    return m.group(1), (m.group(2) or 'msg/').rstrip('/'), m.group(3)


def find_share_dirs(packages, extra=()) -> list[Path]:
    """
    List the candidate ``share`` directories.

    ``extra`` first, then AMENT_PREFIX_PATH, then the prefixes of the installed python
    message packages.
    """
    dirs: list[Path] = [Path(d) for d in extra]
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        dirs.append(Path(prefix) / 'share')
    for pkg in packages:
        try:
            spec = importlib.util.find_spec(pkg)
        except (ImportError, ValueError):
            spec = None
        if spec is None or not spec.origin:
            continue
        for parent in Path(spec.origin).resolve().parents:
            if (parent / 'share' / pkg / 'msg').is_dir():
                dirs.append(parent / 'share')
                break
    dirs.append(Path(sys.prefix) / 'share')
    dirs.append(VENDORED_SHARE)
    out: list[Path] = []
    for d in dirs:
        if d not in out:
            out.append(d)
    return out


def _msg_file(share_dirs, package: str, namespace: str, type_name: str, ext: str) -> Path:
    for share in share_dirs:
        path = Path(share) / package / namespace / (type_name + ext)
        if path.is_file():
            return path
    raise MsgDefError(f'{package}/{namespace}/{type_name}{ext} not found under any of '
                      f'{[str(s) for s in share_dirs]}')


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)   # std::set<std::string>: byte-wise order (ASCII names)


def full_text(msg_type: str, share_dirs) -> str:
    """Return the rosbag2 (Jazzy) ``ros2msg`` schema text of ``msg_type`` (``pkg/msg/Type``)."""
    cache: dict[str, tuple[str, list[str]]] = {}

    def load(name: str) -> tuple[str, list[str]]:
        if name not in cache:
            package, namespace, type_name = _split_name(name)
            path = _msg_file(share_dirs, package, namespace, type_name, '.msg')
            text = path.read_bytes().decode('utf-8')
            cache[name] = (text, _dependencies(text, package))
        return cache[name]

    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise MsgDefError(f'maximum recursion depth resolving the definition of {msg_type}')
        text, deps = load(name)
        result = text
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                result += '\n' + DELIMITER + '\nMSG: ' + dep + '\n' + append(dep, depth - 1)
        return result

    return append(msg_type, 50)


def type_hash(msg_type: str, share_dirs) -> str:
    """Return the RIHS01 hash of ``msg_type`` from its ``.json`` type description."""
    package, namespace, type_name = _split_name(msg_type)
    path = _msg_file(share_dirs, package, namespace, type_name, '.json')
    data = json.loads(path.read_text(encoding='utf-8'))
    full = f'{package}/{namespace}/{type_name}'
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == full:
            return entry['hash_string']
    raise MsgDefError(f'{path}: no type hash for {full}')


def package_version(package: str, share_dirs) -> str:
    for share in share_dirs:
        path = Path(share) / package / 'package.xml'
        if path.is_file():
            m = re.search(r'<version>\s*([^<\s]+)\s*</version>', path.read_text(encoding='utf-8'))
            if m:
                return m.group(1)
    return 'unknown'


def _string_literals(text: str, indent: str, width: int = 99) -> list[str]:
    """
    Return ``text`` as indented string literals, one or more per line of text.

    Concatenated, the literals give ``text`` back.  A line whose literal would be wider than
    ``width`` columns is cut, after a space where possible, into several literals.
    """
    room = width - len(indent)
    out = []
    for piece in text.splitlines(keepends=True):
        while len(repr(piece)) > room:
            cut = 1
            while cut < len(piece) and len(repr(piece[:cut + 1])) <= room:
                cut += 1
            space = piece.rfind(' ', 0, cut)
            if space > 0:
                cut = space + 1
            out.append(indent + repr(piece[:cut]))
            piece = piece[cut:]
        out.append(indent + repr(piece))
    return out


def render(share_dirs, types=TYPES) -> str:
    """Return the text of the generated module."""
    packages = sorted({t.split('/')[0] for t in types})
    lines = [
        '"""',
        'ROS 2 message definitions written by hydroelastic_ros recordings (GENERATED).',
        '',
        'Generated by ``scripts/gen_msgdefs.py`` from the installed ROS 2 (Jazzy) share '
        'directory;',
        'do not edit by hand.  ``SCHEMAS[t]`` is the full ``ros2msg`` schema text as '
        "rosbag2's MCAP",
        'storage plugin writes it, ``TYPE_HASHES[t]`` the RIHS01 type hash.  Kept as data so that',
        '``hydroelastic_ros.io`` needs no ROS packages at run time.',
        '"""',
        '',
        "ROS_DISTRO = 'jazzy'",
        '',
        '#: package versions the definitions were generated from',
        'SOURCE_VERSIONS = {',
    ]
    for pkg in packages:
        lines.append(f'    {pkg!r}: {package_version(pkg, share_dirs)!r},')
    lines += ['}', '', 'TYPE_HASHES = {']
    for t in types:
        lines.append(f'    {t!r}:')
        lines.append(f'        {type_hash(t, share_dirs)!r},')
    lines += ['}', '', 'SCHEMAS = {}']
    for t in types:
        lines.append('')
        lines.append(f'SCHEMAS[{t!r}] = (')
        lines += _string_literals(full_text(t, share_dirs), '    ')
        lines.append(')')
    lines.append('')
    return '\n'.join(lines)


def default_output() -> Path:
    return (Path(__file__).resolve().parent.parent / 'hydroelastic_ros' / 'io' / 'encoding'
            / 'msgdefs.py')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--share', action='append', default=[],
                    help='a ROS share directory holding <pkg>/msg/*.msg (repeatable)')
    ap.add_argument('--output', type=Path, default=default_output())
    ap.add_argument('--check', action='store_true',
                    help='do not write; exit 1 if the output file differs from what would be '
                    'generated')
    args = ap.parse_args(argv)
    packages = sorted({t.split('/')[0] for t in TYPES} | {'std_msgs', 'builtin_interfaces'})
    share_dirs = find_share_dirs(packages, args.share)
    try:
        text = render(share_dirs)
    except MsgDefError as err:
        print(f'gen_msgdefs: {err}', file=sys.stderr)
        return 2
    if args.check:
        current = args.output.read_text(encoding='utf-8') if args.output.exists() else ''
        if current != text:
            print(f'gen_msgdefs: {args.output} is stale; run scripts/gen_msgdefs.py',
                  file=sys.stderr)
            return 1
        return 0
    args.output.write_text(text, encoding='utf-8')
    print(f'wrote {args.output}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

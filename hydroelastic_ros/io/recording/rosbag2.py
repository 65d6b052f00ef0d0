"""
rosbag2 conventions of an MCAP recording that the ``mcap`` library does not know.

What rosbag2's MCAP storage plugin (ROS 2 Jazzy) writes and ``ros2 bag`` expects: the profile
and encodings, the ``offered_qos_profiles`` channel metadata (the YAML of
``serialize_rclcpp_qos_vector``), and the ``rosbag2`` metadata record whose
``serialized_metadata`` is the bag metadata YAML (version 9), laid out as yaml-cpp emits it.
See doc/design.md §5.
"""
from __future__ import annotations

import json
import re
from typing import Any, Mapping, Sequence

from hydroelastic_ros.io.encoding.msgdefs import ROS_DISTRO
from hydroelastic_ros.io.errors import RecordingError

__all__ = ['BAG_METADATA_NAME', 'BAG_METADATA_VERSION', 'DEFAULT_QOS', 'MESSAGE_ENCODING',
           'PROFILE', 'SCHEMA_ENCODING', 'bag_metadata_yaml', 'qos_profiles', 'qos_yaml']

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
BAG_METADATA_NAME = 'rosbag2'
BAG_METADATA_VERSION = 9          # rosbag2 Jazzy
TIME_MAX = 9223372036854775807

_INFINITE = {'sec': 9223372036, 'nsec': 854775807}   # RMW_DURATION_INFINITE as rosbag2 writes it

#: the offered QoS written for a topic unless add_topic overrides it (rclcpp's default
#: publisher profile with depth 10, durations as an endpoint reports them)
DEFAULT_QOS: Mapping[str, Any] = {
    'history': 'keep_last',
    'depth': 10,
    'reliability': 'reliable',
    'durability': 'volatile',
    'deadline': dict(_INFINITE),
    'lifespan': dict(_INFINITE),
    'liveliness': 'automatic',
    'liveliness_lease_duration': dict(_INFINITE),
    'avoid_ros_namespace_conventions': False,
}
_QOS_CHOICES = {  # rmw/qos_string_conversions
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available'),
    'liveliness': ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic', 'unknown',
                   'best_available'),
}
_QOS_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')

_PLAIN = re.compile(r'[A-Za-z_/][A-Za-z0-9_/.\-]*')
_YAML_SPECIAL = {'true', 'false', 'yes', 'no', 'on', 'off', 'null', 'y', 'n', '~'}


def _ystr(s: str) -> str:
    if s and _PLAIN.fullmatch(s) and s.lower() not in _YAML_SPECIAL:
        return s
    return json.dumps(s)      # a double-quoted JSON string is a YAML scalar


def _qos_lines(profiles: Sequence[Mapping[str, Any]], indent: str) -> list[str]:
    lines = []
    for p in profiles:
        body = [
            f"history: {p['history']}",
            f"depth: {int(p['depth'])}",
            f"reliability: {p['reliability']}",
            f"durability: {p['durability']}",
            'deadline:', f"  sec: {p['deadline']['sec']}", f"  nsec: {p['deadline']['nsec']}",
            'lifespan:', f"  sec: {p['lifespan']['sec']}", f"  nsec: {p['lifespan']['nsec']}",
            f"liveliness: {p['liveliness']}",
            'liveliness_lease_duration:',
            f"  sec: {p['liveliness_lease_duration']['sec']}",
            f"  nsec: {p['liveliness_lease_duration']['nsec']}",
            'avoid_ros_namespace_conventions: '
            + ('true' if p['avoid_ros_namespace_conventions'] else 'false'),
        ]
        lines.append(indent + '- ' + body[0])
        lines.extend(indent + '  ' + b for b in body[1:])
    return lines


def qos_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """Return the ``offered_qos_profiles`` channel metadata (``serialize_rclcpp_qos_vector``)."""
    if not profiles:
        return '[]'
    return '\n'.join(_qos_lines(profiles, ''))


def _duration(value: Any, key: str) -> dict:
    if value is None or (isinstance(value, str) and value == 'infinite'):
        return dict(_INFINITE)
    if isinstance(value, Mapping):
        try:
            sec, nsec = int(value['sec']), int(value['nsec'])
        except (KeyError, TypeError, ValueError):
            raise RecordingError(f'QoS {key}: expected {{sec, nsec}}, got {value!r}') from None
    elif isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0:
        sec = int(value)
        nsec = int(round((value - sec) * 1e9))
    else:
        raise RecordingError(f'QoS {key}: expected seconds >= 0, {{sec, nsec}} or None, '
                             f'got {value!r}')
    if sec < 0 or not 0 <= nsec < 10 ** 9:
        raise RecordingError(f'QoS {key}: out of range {{sec: {sec}, nsec: {nsec}}}')
    return {'sec': sec, 'nsec': nsec}


def _qos_profile(override: Mapping[str, Any]) -> dict:
    unknown = set(override) - set(DEFAULT_QOS)
    if unknown:
        raise RecordingError(f'QoS: unknown keys {sorted(unknown)}; expected some of '
                             f'{list(DEFAULT_QOS)}')
    p = {**DEFAULT_QOS, **override}
    for key, choices in _QOS_CHOICES.items():
        if p[key] not in choices:
            raise RecordingError(f'QoS {key}: {p[key]!r} is not one of {list(choices)}')
    depth = p['depth']
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
        raise RecordingError(f'QoS depth: expected an integer >= 0, got {depth!r}')
    for key in _QOS_DURATIONS:
        p[key] = _duration(p[key], key)
    p['avoid_ros_namespace_conventions'] = bool(p['avoid_ros_namespace_conventions'])
    return p


def qos_profiles(qos: Any) -> list[dict]:
    """
    Return the offered QoS profiles of a topic, checked and completed.

    ``qos``: None (:data:`DEFAULT_QOS`), a mapping overriding some of its keys, or a list of
    such mappings; RecordingError naming the key on a bad value.
    """
    if qos is None:
        return [_qos_profile({})]
    if isinstance(qos, Mapping):
        return [_qos_profile(qos)]
    if isinstance(qos, (list, tuple)) and all(isinstance(q, Mapping) for q in qos):
        return [_qos_profile(q) for q in qos]
    raise RecordingError(f'QoS: expected a mapping or a list of mappings, got '
                         f'{type(qos).__name__}')


def bag_metadata_yaml(file_name: str, topics: Sequence[Any], count: int, t_min: int,
                      t_max: int) -> str:
    """
    Return the rosbag2 ``serialized_metadata`` (yaml-cpp layout of ``BagMetadata``, v9).

    ``topics``: objects with ``name``, ``msg_type``, ``profiles`` (offered QoS, as from
    :func:`qos_profiles`), ``type_hash`` and ``count``; ``count``/``t_min``/``t_max``: number of
    messages and their first and last log times (ns).
    """
    start = t_min if count else TIME_MAX
    duration = t_max - t_min if count else 0
    name = _ystr(file_name)
    lines = [
        f'version: {BAG_METADATA_VERSION}',
        'storage_identifier: mcap',
        'duration:', f'  nanoseconds: {duration}',
        'starting_time:', f'  nanoseconds_since_epoch: {start}',
        f'message_count: {count}',
    ]
    if topics:
        lines.append('topics_with_message_count:')
        for t in topics:
            lines += [
                '  - topic_metadata:',
                f'      name: {_ystr(t.name)}',
                f'      type: {t.msg_type}',
                f'      serialization_format: {MESSAGE_ENCODING}',
            ]
            if t.profiles:
                lines.append('      offered_qos_profiles:')
                lines += _qos_lines(t.profiles, '        ')
            else:
                lines.append('      offered_qos_profiles: []')
            lines += [f'      type_description_hash: {_ystr(t.type_hash)}',
                      f'    message_count: {t.count}']
    else:
        lines.append('topics_with_message_count: []')
    lines += [
        'compression_format: ""',
        'compression_mode: ""',
        'relative_file_paths:', f'  - {name}',
        'files:', f'  - path: {name}',
        '    starting_time:', f'      nanoseconds_since_epoch: {start}',
        '    duration:', f'      nanoseconds: {duration}',
        f'    message_count: {count}',
        'custom_data: ~',
        f'ros_distro: {ROS_DISTRO}',
    ]
    return '\n'.join(lines)

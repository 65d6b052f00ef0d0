"""
The node's parameters through rclpy's public API (doc/design.md §5).

:data:`..core.dynamics.config.SPECS` is the one table of parameters: each becomes a declared ROS
parameter with a ``ParameterDescriptor`` (description, ``read_only``, ``FloatingPointRange`` /
``IntegerRange``). The node is created with ``automatically_declare_parameters_from_overrides``,
so the values given on the command line or in a params file are declared parameters that
:func:`read_config` reads (``get_parameters_by_prefix``) and validates into a frozen
:class:`~..core.dynamics.config.RunConfig`; they are then declared again with their descriptors and
the validated values (an int given for a double in a YAML file becomes the double). Run-time
changes are checked here (:func:`check_changes`) and applied by the node between two steps.
"""
from __future__ import annotations

import array
import importlib

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.parameter import Parameter

from ..core.dynamics.config import check_value, RunConfig, SPEC_BY_NAME, SPECS, validate
from ..core.loads.structural import check_stations
from ..io.errors import ParameterError
from ..io.files.params import ROS_OWN

__all__ = ['check_changes', 'declare', 'descriptor', 'message_class', 'parameter_value',
           'read_config', 'station_refusal', 'STATION_PARAMETERS']

_PTYPE = {'double': Parameter.Type.DOUBLE, 'int': Parameter.Type.INTEGER,
          'bool': Parameter.Type.BOOL, 'string': Parameter.Type.STRING,
          'double_array': Parameter.Type.DOUBLE_ARRAY,
          'string_array': Parameter.Type.STRING_ARRAY}
# the station parameters: read-only; a run-time attempt is refused by rclpy, and its reason
# (with the value's own problem, if any) is shown on /diagnostics
STATION_PARAMETERS = ('load_station_names', 'load_station_x', 'sensor_station_names',
                      'sensor_station_x')


def message_class(msg_type: str):
    """Return the rclpy message class of a ``pkg/msg/Type`` name."""
    pkg, _, name = msg_type.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def descriptor(spec, read_only: bool | None = None) -> ParameterDescriptor:
    """Return the ParameterDescriptor of one :data:`..core.dynamics.config.SPECS` entry."""
    d = ParameterDescriptor(name=spec.name, type=_PTYPE[spec.kind].value,
                            description=spec.description,
                            read_only=spec.read_only if read_only is None else read_only)
    if spec.kind == 'double' and spec.low is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                     to_value=float(spec.high), step=0.0)]
    elif spec.kind == 'int' and spec.low is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                        step=1)]
    elif spec.kind == 'double_array' and spec.low is not None:
        d.additional_constraints = (f'each element in [{spec.low:g}, {spec.high:g}]'
                                    + (f'; exactly {spec.length} elements'
                                       if spec.length else ''))
    return d


def parameter_value(spec, value):
    """Turn a value as rclpy gives it (``array('d')`` for double arrays) into the config's form."""
    if isinstance(value, array.array) or (spec.kind in ('double_array', 'string_array')
                                          and isinstance(value, tuple)):
        value = list(value)
    if spec.kind == 'double' and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    return value


def read_config(node) -> RunConfig:
    """
    Validate the parameters given at start-up into a RunConfig (ParameterError: refused).

    They are the node's declared parameters (declared from the overrides); those of
    :data:`SPECS` are undeclared again, for :func:`declare` to declare with descriptors.
    """
    values = {}
    for name, p in node.get_parameters_by_prefix('').items():
        if name in ROS_OWN or name.startswith('qos_overrides.'):
            continue
        spec = SPEC_BY_NAME.get(name)
        values[name] = parameter_value(spec, p.value) if spec else p.value
    try:
        cfg = validate(values)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    for name in values:
        node.undeclare_parameter(name)
    return cfg


def declare(node, cfg: RunConfig) -> None:
    """Declare every parameter of :data:`SPECS` with its descriptor and its value in ``cfg``."""
    for spec in SPECS:
        v = getattr(cfg, spec.name)
        if spec.kind in ('double_array', 'string_array'):
            v = [float(x) for x in v] if spec.kind == 'double_array' else list(v)
            if not v:   # an empty array cannot carry its type: set it, then lock it
                ptype = _PTYPE[spec.kind]
                node.declare_parameter(spec.name, ptype, descriptor(spec, read_only=False),
                                       ignore_override=True)
                node.set_parameters([Parameter(spec.name, ptype, [])])
                node.set_descriptor(spec.name, descriptor(spec))
                continue
        elif spec.kind == 'double':
            v = float(v)
        node.declare_parameter(spec.name, v, descriptor(spec), ignore_override=True)


def check_changes(params, sim_time: bool) -> tuple[dict, str | None]:
    """
    Check run-time parameter changes: (the changes by name, None) or ({}, the reason refused).

    ``use_sim_time`` can only be set at start-up; the other ROS parameters pass untouched.
    """
    changes = {}
    for p in params:
        spec = SPEC_BY_NAME.get(p.name)
        if spec is None:
            if p.name in ROS_OWN:
                if p.name == 'use_sim_time' and bool(p.value) != sim_time:
                    return {}, 'use_sim_time: can only be set at start-up'
                continue
            return {}, f'{p.name}: unknown parameter'
        try:
            changes[p.name] = check_value(spec, parameter_value(spec, p.value))
        except ValueError as exc:
            return {}, str(exc)
    return changes, None


def station_refusal(p, structural, nodes_x) -> str:
    """
    Return why a run-time change of station parameter ``p`` is refused (it is read-only).

    With what is wrong with the value itself, if anything (``structural``: the node's
    :class:`~..io.encoding.structural_topics.StructuralTopics`; ``nodes_x``: the basis' beam
    nodes).
    """
    spec = SPEC_BY_NAME[p.name]
    why = 'read-only: stations are set at start-up'
    try:
        value = check_value(spec, parameter_value(spec, p.value))
        kind = p.name.rsplit('_', 1)[0]
        m = structural.outputs.model
        held = m.load_stations if kind == 'load_station' else m.sensor_stations
        names = value if p.name.endswith('_names') else [h.name for h in held]
        xs = value if p.name.endswith('_x') else [h.x for h in held]
        check_stations(kind, names, xs, nodes_x)
    except ValueError as exc:
        why += f'; the value is also invalid: {exc}'
    return f'{p.name} refused ({why})'

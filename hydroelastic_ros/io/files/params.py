"""
ROS 2 parameter files → :class:`~...core.dynamics.config.RunConfig`.

Accepts the standard layout of ``--params-file``::

    hydroelastic_node:          # or /**, or a namespaced /veh1/hydroelastic_node
      ros__parameters:
        integration_rate_hz: 1000.0

Several matching sections are merged in file order (later wins), as rcl does.
"""
from __future__ import annotations

from pathlib import Path

import yaml

from .yaml_load import read_text, safe_load
from ..errors import ParameterError
from ...core.dynamics.config import RunConfig, validate

NODE_NAME = 'hydroelastic_node'
ROS_OWN = ('use_sim_time', 'start_type_description_service')   # parameters rclpy declares


def _matches(key: str, node_name: str) -> bool:
    if key in ('/**', '**'):
        return True
    k = key.lstrip('/')
    return k == node_name or k.endswith('/' + node_name) or k == f'**/{node_name}'


def parameters_from_yaml(text: str, *, source: str = 'parameters',
                         node_name: str = NODE_NAME) -> dict:
    """Return the merged ``ros__parameters`` mapping for ``node_name`` (raises ParameterError)."""
    try:
        doc = safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark is not None else ''
        raise ParameterError(f'{source}: malformed YAML{where}') from None
    if not isinstance(doc, dict):
        raise ParameterError(f'{source}: expected a mapping of node names to ros__parameters')
    merged: dict = {}
    found = False
    for key, section in doc.items():
        if not isinstance(key, str) or not _matches(key, node_name):
            continue
        if not isinstance(section, dict) or set(section) != {'ros__parameters'}:
            raise ParameterError(f'{source}: {key}: expected exactly one key ros__parameters')
        params = section['ros__parameters']
        if not isinstance(params, dict):
            raise ParameterError(f'{source}: {key}.ros__parameters: expected a mapping')
        merged.update(params)
        found = True
    if not found:
        raise ParameterError(f'{source}: no section for {node_name} (or /**) with '
                             f'ros__parameters')
    return merged


def load_params(path: str | Path | None, *, overrides: dict | None = None) -> RunConfig:
    """Read a parameter file (None = defaults) and validate it with ``overrides`` on top."""
    values: dict = {}
    if path is not None:
        text = read_text(path, 'parameter', ParameterError)
        values = parameters_from_yaml(text, source=Path(path).name)
    values.update(overrides or {})
    try:
        return validate(values, allow=ROS_OWN)
    except ValueError as exc:
        src = Path(path).name if path is not None else 'parameters'
        raise ParameterError(f'{src}: {exc}') from None

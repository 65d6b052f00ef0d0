"""Run-time configuration shared by the node and the replay: one table of parameters.

Each :class:`ParamSpec` carries the name, type, default, range, read-only flag and the
description that the node turns into a ROS ``ParameterDescriptor`` and that
``config/node.yaml`` documents. Defaults that depend on the basis (thrust point at the
tail, tip station at the nose) are ``None`` here and resolved when the basis is known.

:func:`validate` turns a plain mapping into a frozen :class:`RunConfig`, rejecting unknown
keys and out-of-range values with a message that names the parameter, the value and the
expected range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any


@dataclass(frozen=True)
class ParamSpec:
    name: str
    kind: str                 # 'double', 'int', 'bool', 'string', 'double_array'
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False
    length: int | None = None  # fixed length of a double array


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec('basis_file', 'string', '', 'Wet modal basis (.npz) from hydroelastic_modes; '
              'empty = the shipped Case A basis of the paper body', read_only=True),
    ParamSpec('integration_rate_hz', 'double', 1000.0, 'Fixed integration rate of the '
              'coupled rigid-elastic stepper (Hz)', 50.0, 20000.0, read_only=True),
    ParamSpec('publish_rate_hz', 'double', 250.0, 'Rate of odom, pose, modal_state and '
              'tip_deflection (Hz); must divide into whole integration steps', 1.0, 20000.0,
              read_only=True),
    ParamSpec('gravity_mps2', 'double', 9.80665, 'Gravity (m/s^2); 0 disables gravity and '
              'buoyancy', 0.0, 30.0, read_only=True),
    ParamSpec('modal_damping_ratio', 'double', 0.02, 'Modal damping ratio of every retained '
              'wet mode (unless modal_damping_ratios is given)', 0.0, 1.0, read_only=True),
    ParamSpec('modal_damping_ratios', 'double_array', [], 'Per-mode damping ratios, in basis '
              'order after truncation; empty = use modal_damping_ratio', 0.0, 1.0,
              read_only=True),
    ParamSpec('max_modes', 'int', 0, 'Keep at most this many wet elastic modes (lowest '
              'frequencies first); 0 = all', 0, 1000, read_only=True),
    ParamSpec('max_mode_frequency_hz', 'double', 120.0, 'Drop wet modes above this frequency '
              '(Hz); the default keeps what the default 250 Hz publish rate resolves '
              '(below its Nyquist frequency); 0 = no limit', 0.0, 1e6, read_only=True),
    ParamSpec('thrust_point_x', 'double', None, 'Body-x station (m, from the centre of mass) '
              'where cmd_wrench acts; default the tail end', -1e4, 1e4, read_only=True),
    ParamSpec('tip_station_x', 'double', None, 'Body-x station (m, from the centre of mass) '
              'of tip_deflection; default the nose', -1e4, 1e4),
    ParamSpec('initial_position', 'double_array', [0.0, 0.0, -10.0], 'Initial position of '
              'base_link in world (ENU, m); default 10 m below the free surface', -1e7, 1e7,
              length=3),
    ParamSpec('initial_rpy_deg', 'double_array', [0.0, 0.0, 0.0], 'Initial roll, pitch, yaw '
              'of base_link in world (deg, REP-103 intrinsic Z-Y-X)', -360.0, 360.0, length=3),
    ParamSpec('linear_damping', 'double_array', [0.0] * 6, 'Diagonal linear damping of the '
              'rigid body [surge, sway, heave, roll, pitch, yaw] (N s/m, N m s/rad)', 0.0, 1e9,
              read_only=True, length=6),
    ParamSpec('quadratic_damping', 'double_array', [0.0] * 6, 'Diagonal quadratic damping '
              '(N s^2/m^2, N m s^2/rad^2)', 0.0, 1e9, read_only=True, length=6),
    ParamSpec('command_timeout_s', 'double', 0.5, 'A command older than this falls back to '
              'zero wrench (s)', 0.001, 3600.0),
    ParamSpec('max_force_n', 'double', 1.0e5, 'Commanded force components are clamped to '
              '+/- this (N)', 0.0, 1e9),
    ParamSpec('max_torque_nm', 'double', 1.0e5, 'Commanded torque components are clamped to '
              '+/- this (N m)', 0.0, 1e9),
    ParamSpec('world_frame', 'string', 'world', 'Frame id of the world (ENU)', read_only=True),
    ParamSpec('body_frame', 'string', 'base_link', 'Frame id of the body (FLU); cmd_wrench '
              'must carry it (or an empty frame_id)', read_only=True),
    ParamSpec('record_path', 'string', '', 'Record commands and outputs to this MCAP file '
              '(refuses an existing file); empty = no recording', read_only=True),
)
SPEC_BY_NAME = {s.name: s for s in SPECS}


@dataclass(frozen=True)
class RunConfig:
    """Validated run-time configuration (see :data:`SPECS` for meaning and ranges)."""

    basis_file: str = ''
    integration_rate_hz: float = 1000.0
    publish_rate_hz: float = 250.0
    gravity_mps2: float = 9.80665
    modal_damping_ratio: float = 0.02
    modal_damping_ratios: tuple[float, ...] = ()
    max_modes: int = 0
    max_mode_frequency_hz: float = 120.0
    thrust_point_x: float | None = None
    tip_station_x: float | None = None
    initial_position: tuple[float, float, float] = (0.0, 0.0, -10.0)
    initial_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    linear_damping: tuple[float, ...] = (0.0,) * 6
    quadratic_damping: tuple[float, ...] = (0.0,) * 6
    command_timeout_s: float = 0.5
    max_force_n: float = 1.0e5
    max_torque_nm: float = 1.0e5
    world_frame: str = 'world'
    body_frame: str = 'base_link'
    record_path: str = ''
    extra: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def dt(self) -> float:
        return 1.0 / self.integration_rate_hz

    def as_dict(self) -> dict:
        """JSON-able mapping of every set value (what a recording stores as ``parameters``;
        :func:`validate` of it gives this configuration back)."""
        out = {}
        for name in config_fields():
            v = getattr(self, name)
            if v is not None:
                out[name] = list(v) if isinstance(v, tuple) else v
        return out

    @property
    def steps_per_publish(self) -> int:
        return int(round(self.integration_rate_hz / self.publish_rate_hz))


def check_value(spec: ParamSpec, value: Any) -> Any:
    """Validate one value against its spec; return it normalised, or raise ValueError."""
    n = spec.name
    if value is None and spec.default is None:
        return None
    if spec.kind == 'string':
        if not isinstance(value, str):
            raise ValueError(f'{n}: expected a string, got {value!r}')
        if n.endswith('_frame') and (not value or any(c.isspace() for c in value)):
            raise ValueError(f'{n}: expected a non-empty frame id without spaces, got {value!r}')
        return value
    if spec.kind == 'bool':
        if not isinstance(value, bool):
            raise ValueError(f'{n}: expected true or false, got {value!r}')
        return value
    if spec.kind == 'double_array':
        if not isinstance(value, (list, tuple)):
            raise ValueError(f'{n}: expected a list of numbers, got {value!r}')
        if spec.length is not None and len(value) != spec.length:
            raise ValueError(f'{n}: expected {spec.length} numbers, got {len(value)}')
        return tuple(_number(ParamSpec(f'{n}[{i}]', 'double', 0.0, '', spec.low, spec.high), v)
                     for i, v in enumerate(value))
    if spec.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f'{n}: expected an integer, got {value!r}')
        return int(_number(spec, value))
    return _number(spec, value)


def _number(spec: ParamSpec, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{spec.name}: expected a number, got {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f'{spec.name}: expected a finite number, got {value!r}')
    if (spec.low is not None and v < spec.low) or (spec.high is not None and v > spec.high):
        raise ValueError(f'{spec.name}: {value!r} is out of range [{spec.low:g}, {spec.high:g}]')
    return v


def validate(values: dict[str, Any], *, allow: tuple[str, ...] = ()) -> RunConfig:
    """A :class:`RunConfig` from a mapping of parameter names; unknown names are errors
    unless listed in ``allow`` (e.g. ROS's own ``use_sim_time``), kept in ``extra``."""
    kw: dict[str, Any] = {}
    extra: dict[str, Any] = {}
    for name, value in values.items():
        if name in allow:
            extra[name] = value
            continue
        spec = SPEC_BY_NAME.get(name)
        if spec is None:
            known = ', '.join(sorted(SPEC_BY_NAME))
            raise ValueError(f'{name}: unknown parameter (known: {known})')
        kw[name] = check_value(spec, value)
    cfg = RunConfig(**kw, extra=extra)
    dt_ns = 1e9 / cfg.integration_rate_hz
    if abs(dt_ns - round(dt_ns)) > 1e-6:
        raise ValueError(f'integration_rate_hz: {cfg.integration_rate_hz:g} Hz is not a whole '
                         f'number of nanoseconds per step (1e9/rate = {dt_ns:g})')
    ratio = cfg.integration_rate_hz / cfg.publish_rate_hz
    if cfg.publish_rate_hz > cfg.integration_rate_hz or abs(ratio - round(ratio)) > 1e-9:
        raise ValueError(f'publish_rate_hz: {cfg.publish_rate_hz:g} must divide '
                         f'integration_rate_hz {cfg.integration_rate_hz:g} into whole steps')
    return cfg


def config_fields() -> tuple[str, ...]:
    return tuple(f.name for f in fields(RunConfig) if f.name != 'extra')

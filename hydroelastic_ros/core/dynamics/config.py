"""
Run-time configuration shared by the node and the replay: one table of parameters.

Each :class:`ParamSpec` carries the name, type, default, range, read-only flag and the
description that the node turns into a ROS ``ParameterDescriptor`` and that
``config/node.yaml`` documents. Defaults that depend on the basis are resolved when the
basis is known (doc/design.md §5): the thrust point (``None``: the tail), the tip station
(``None``: the nose) and the command clamps (``0``: derived from the body by
:func:`body_limits`).

:func:`validate` turns a plain mapping into a frozen :class:`RunConfig`, rejecting unknown
keys and out-of-range values with a ``ValueError`` that names the parameter, the value and
the expected range. The checks shared with the node live here once: :func:`check_value`
(one parameter), :func:`step_ns` (whole nanoseconds per step) and :func:`check_station`
(a body-x station inside the body).
"""
from __future__ import annotations

import array
from dataclasses import dataclass, field, fields, replace
import math
from typing import Any

import numpy as np

# Derived command clamps (doc/design.md §5): max_force_n = FORCE_BODY_WEIGHTS · m g₀ with the
# structural mass m and standard gravity g₀ (whatever gravity_mps2 is); max_torque_nm = that
# force times the body length L, the largest moment such a force has about the origin when
# applied anywhere on the body.
FORCE_BODY_WEIGHTS = 4.0
STANDARD_GRAVITY = 9.80665
_MAX_REPR = 80
# largest ocean current accepted (m/s): tidal races reach ~5 m/s; anything above 20 is a typo
MAX_CURRENT_MPS = 20.0


@dataclass(frozen=True)
class ParamSpec:
    """Name, type, default, range and description of one run-time parameter."""

    name: str
    kind: str                 # 'double', 'int', 'bool', 'string', 'double_array', 'string_array'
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
    ParamSpec('current_velocity', 'double_array', [0.0, 0.0, 0.0], 'Ocean current in world '
              '(ENU, m/s), used in every relative-velocity term of the manoeuvring loads; '
              f'|v| <= {MAX_CURRENT_MPS:g} m/s', -MAX_CURRENT_MPS, MAX_CURRENT_MPS, length=3),
    ParamSpec('debug_wrenches', 'bool', False, 'Publish the rigid resultant of each load '
              'term (buoyancy, gravity, drag, cross_flow, hull_lift, fins, command) on '
              '~/debug/<term> (WrenchStamped, body frame, about the origin) at every output '
              'step, for tuning coefficients', read_only=True),
    ParamSpec('command_timeout_s', 'double', 0.5, 'A command older than this falls back to '
              'zero wrench (s)', 0.001, 3600.0),
    ParamSpec('max_force_n', 'double', 0.0, 'Commanded force components are clamped to '
              '+/- this (N); 0 = derived from the body: 4 x its structural weight m g '
              '(standard g), above any thruster or fin', 0.0, 1e9),
    ParamSpec('max_torque_nm', 'double', 0.0, 'Commanded torque components are clamped to '
              '+/- this (N m); 0 = derived from the body: the derived max_force_n times the '
              'body length', 0.0, 1e9),
    ParamSpec('load_station_names', 'string_array', [], 'Names of the internal-load stations '
              '(topics loads/<name>); empty = the defaults midship, quarter_aft, quarter_fwd '
              'and fin_root (when the body has fins)', read_only=True),
    ParamSpec('load_station_x', 'double_array', [], 'Body-x of each load station (m, from the '
              'origin), as many as load_station_names', -1e4, 1e4, read_only=True),
    ParamSpec('sensor_station_names', 'string_array', [], 'Names of the sensor sections '
              '(topics sensor/<name>: pose of the deformed section in base_link); none by '
              'default', read_only=True),
    ParamSpec('sensor_station_x', 'double_array', [], 'Body-x of each sensor section (m, '
              'from the origin), as many as sensor_station_names', -1e4, 1e4, read_only=True),
    ParamSpec('structural_rate_hz', 'double', 50.0, 'Rate of loads/<station> and '
              'sensor/<station> (Hz), at most publish_rate_hz: the first publish step of each '
              'period. Loads at this rate alias modes above its half', 0.1, 20000.0,
              read_only=True),
    ParamSpec('marker_rate_hz', 'double', 20.0, 'Rate of body_markers (MarkerArray: deformed '
              'axis coloured by |bending moment|, undeformed outline) (Hz), at most '
              'publish_rate_hz: the first publish step of each period', 0.1, 20000.0,
              read_only=True),
    ParamSpec('deflection_scale', 'double', 3000.0, 'Exaggeration of the deflection in '
              'body_markers (1 = true scale); the default shows the trim sag of the '
              'default vehicle (3e-5 m at the nose) as 0.1 m, 3 % of its length', 0.0, 1e6),
    ParamSpec('world_frame', 'string', 'world', 'Frame id of the world (ENU)', read_only=True),
    ParamSpec('body_frame', 'string', 'base_link', 'Frame id of the body (FLU); cmd_wrench '
              'must carry it (or an empty frame_id)', read_only=True),
    ParamSpec('record_path', 'string', '', 'Record commands and outputs to this MCAP file '
              '(refuses an existing file); empty = no recording', read_only=True),
    # water exit and entry (a basis family as basis_file; doc/exit.md)
    ParamSpec('initial_velocity', 'double_array', [0.0] * 6, 'Initial body velocity of '
              'base_link [u, v, w, p, q, r] (body frame FLU, m/s and rad/s)', -1e4, 1e4,
              read_only=True, length=6),
    ParamSpec('free_surface_z', 'double', 0.0, 'World height of the free surface (m); a basis '
              'family computes the wetted fraction against it', -1e7, 1e7, read_only=True),
    ParamSpec('exit_force_model', 'string', 'lagrange', 'Added-mass rate force of a basis '
              'family run: lagrange (d/dt[(M+A)v] - 1/2 v^T dA/dq v, conserves energy) or '
              'momentum (von Karman d/dt[(M+A)v], loses 1/2 v^T dA/dt v)', read_only=True),
)
EXIT_FORCE_MODELS = ('lagrange', 'momentum')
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
    current_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    debug_wrenches: bool = False
    load_station_names: tuple[str, ...] = ()
    load_station_x: tuple[float, ...] = ()
    sensor_station_names: tuple[str, ...] = ()
    sensor_station_x: tuple[float, ...] = ()
    structural_rate_hz: float = 50.0
    marker_rate_hz: float = 20.0
    deflection_scale: float = 3000.0
    command_timeout_s: float = 0.5
    max_force_n: float = 0.0
    max_torque_nm: float = 0.0
    world_frame: str = 'world'
    body_frame: str = 'base_link'
    record_path: str = ''
    initial_velocity: tuple[float, ...] = (0.0,) * 6
    free_surface_z: float = 0.0
    exit_force_model: str = 'lagrange'
    extra: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def dt(self) -> float:
        """Integration step (s)."""
        return 1.0 / self.integration_rate_hz

    def as_dict(self) -> dict:
        """
        JSON-able mapping of every set value.

        What a recording stores as ``parameters``; :func:`validate` of it gives this
        configuration back.
        """
        out = {}
        for name in config_fields():
            v = getattr(self, name)
            if v is not None:
                out[name] = list(v) if isinstance(v, tuple) else v
        return out

    @property
    def steps_per_publish(self) -> int:
        """Integration steps per published output."""
        return int(round(self.integration_rate_hz / self.publish_rate_hz))


def _short(value: Any) -> str:
    """``repr(value)`` cut to a length that keeps an error message on one short line."""
    try:
        text = repr(value)
    except Exception:                       # a repr that fails still gives a message
        text = f'<{type(value).__name__}>'
    return text if len(text) <= _MAX_REPR else text[:_MAX_REPR - 3] + '...'


def _sequence(value: Any) -> list | None:
    """Return the items of a list, tuple, ``array.array`` or 1-D numpy array; None otherwise."""
    if isinstance(value, (list, tuple)):
        return list(value)
    if isinstance(value, array.array):
        return value.tolist()
    if isinstance(value, np.ndarray) and value.ndim == 1:
        return value.tolist()
    return None


def check_value(spec: ParamSpec, value: Any) -> Any:
    """
    Validate one value against its spec and return it normalised.

    Any value either comes back as the declared type (``float``, ``int``, ``bool``,
    ``str`` or a tuple of floats) inside the declared range, or raises ``ValueError`` whose
    message starts with the parameter name; never another exception. Double arrays accept a
    list, tuple, ``array.array`` (what rclpy hands a set-parameters callback) or a 1-D
    numpy array.
    """
    n = spec.name
    if value is None and spec.default is None:
        return None
    if spec.kind == 'string':
        if not isinstance(value, str):
            raise ValueError(f'{n}: expected a string, got {_short(value)}')
        if n.endswith('_frame') and (not value or any(c.isspace() for c in value)):
            raise ValueError(f'{n}: expected a non-empty frame id without spaces, got '
                             f'{_short(value)}')
        return value
    if spec.kind == 'bool':
        if not isinstance(value, bool):
            raise ValueError(f'{n}: expected true or false, got {_short(value)}')
        return value
    if spec.kind == 'string_array':
        items = _sequence(value)
        if items is None or not all(isinstance(v, str) for v in items):
            raise ValueError(f'{n}: expected a list of strings, got {_short(value)}')
        return tuple(items)
    if spec.kind == 'double_array':
        items = _sequence(value)
        if items is None:
            raise ValueError(f'{n}: expected a list of numbers, got {_short(value)}')
        if spec.length is not None and len(items) != spec.length:
            raise ValueError(f'{n}: expected {spec.length} numbers, got {len(items)}')
        out = tuple(_number(ParamSpec(f'{n}[{i}]', 'double', 0.0, '', spec.low, spec.high), v)
                    for i, v in enumerate(items))
        if n == 'current_velocity' and math.hypot(*out) > MAX_CURRENT_MPS:
            raise ValueError(f'{n}: |{list(out)}| = {math.hypot(*out):g} m/s exceeds '
                             f'{MAX_CURRENT_MPS:g} m/s')
        return out
    if spec.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f'{n}: expected an integer, got {_short(value)}')
        return int(_number(spec, value))
    return _number(spec, value)


def _number(spec: ParamSpec, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{spec.name}: expected a number, got {_short(value)}')
    try:
        v = float(value)
    except OverflowError:                   # an int beyond the double range
        v = math.inf
    if not math.isfinite(v):
        raise ValueError(f'{spec.name}: expected a finite number, got {_short(value)}')
    if (spec.low is not None and v < spec.low) or (spec.high is not None and v > spec.high):
        raise ValueError(f'{spec.name}: {_short(value)} is out of range '
                         f'[{spec.low:g}, {spec.high:g}]')
    return v


def step_ns(rate_hz: float) -> int:
    """
    Whole nanoseconds per integration step at ``rate_hz``.

    Raises ``ValueError`` naming ``integration_rate_hz`` unless 1e9/rate is a whole number
    of nanoseconds (to 1e-6 ns), so that step times t0 + k·dt are exact integers.
    """
    dt = 1e9 / rate_hz
    if not math.isfinite(dt) or abs(dt - round(dt)) > 1e-6 or round(dt) < 1:
        raise ValueError(f'integration_rate_hz: {rate_hz:g} Hz is not a whole number of '
                         f'nanoseconds per step (1e9/rate = {dt:g})')
    return int(round(dt))


def check_station(name: str, x: float, nodes_x) -> float:
    """
    Check that a body-x station (m) lies inside the body; return it clipped onto the ends.

    ``nodes_x`` are the beam nodes (body frame, ascending). A station more than 1e-9 m
    outside ``[nodes_x[0], nodes_x[-1]]`` raises ``ValueError`` naming ``name``; one within
    that tolerance is clipped onto the end.
    """
    ends = np.asarray(nodes_x, dtype=float)
    lo, hi = float(ends[0]), float(ends[-1])
    x = float(x)
    if not lo - 1e-9 <= x <= hi + 1e-9:
        raise ValueError(f'{name}: {x:g} m is outside the body [{lo:g}, {hi:g}] m '
                         f'(body frame)')
    return min(max(x, lo), hi)


def body_limits(mass_kg: float, length_m: float) -> tuple[float, float]:
    """
    Command clamps derived from the body: ``(max_force_n, max_torque_nm)``.

    ``F = FORCE_BODY_WEIGHTS · m · g₀`` (4 structural body weights at standard gravity: AUV
    and torpedo propulsors and fins deliver well under one, a launch booster a few) and
    ``T = F · L``, the largest moment of such a force applied anywhere on a body of length
    ``L`` about its centre of mass.
    """
    force = FORCE_BODY_WEIGHTS * float(mass_kg) * STANDARD_GRAVITY
    return force, force * float(length_m)


def resolve_body_limits(cfg: RunConfig, mass_kg: float, length_m: float) -> RunConfig:
    """``cfg`` with a ``max_force_n`` / ``max_torque_nm`` of 0 replaced by :func:`body_limits`."""
    force, torque = body_limits(mass_kg, length_m)
    return replace(cfg, max_force_n=cfg.max_force_n or force,
                   max_torque_nm=cfg.max_torque_nm or torque)


def validate(values: dict[str, Any], *, allow: tuple[str, ...] = ()) -> RunConfig:
    """
    Build a :class:`RunConfig` from a mapping of parameter names.

    Unknown names are errors unless listed in ``allow`` (e.g. ROS's own ``use_sim_time``),
    kept in ``extra``. Every error is a ``ValueError`` naming the parameter.
    """
    kw: dict[str, Any] = {}
    extra: dict[str, Any] = {}
    for name, value in values.items():
        if name in allow:
            extra[name] = value
            continue
        spec = SPEC_BY_NAME.get(name) if isinstance(name, str) else None
        if spec is None:
            known = ', '.join(sorted(SPEC_BY_NAME))
            raise ValueError(f'{_short(name)}: unknown parameter (known: {known})')
        kw[name] = check_value(spec, value)
    cfg = RunConfig(**kw, extra=extra)
    step_ns(cfg.integration_rate_hz)
    ratio = cfg.integration_rate_hz / cfg.publish_rate_hz
    if cfg.publish_rate_hz > cfg.integration_rate_hz or abs(ratio - round(ratio)) > 1e-9:
        raise ValueError(f'publish_rate_hz: {cfg.publish_rate_hz:g} must divide '
                         f'integration_rate_hz {cfg.integration_rate_hz:g} into whole steps')
    for name in ('structural_rate_hz', 'marker_rate_hz'):
        rate = getattr(cfg, name)
        if rate > cfg.publish_rate_hz:
            raise ValueError(f'{name}: {rate:g} Hz exceeds publish_rate_hz '
                             f'{cfg.publish_rate_hz:g} Hz')
    if cfg.exit_force_model not in EXIT_FORCE_MODELS:
        raise ValueError(f'exit_force_model: {cfg.exit_force_model!r}, expected one of '
                         f'{", ".join(EXIT_FORCE_MODELS)}')
    for kind in ('load_station', 'sensor_station'):
        names, xs = getattr(cfg, f'{kind}_names'), getattr(cfg, f'{kind}_x')
        if len(names) != len(xs):
            raise ValueError(f'{kind}_names has {len(names)} entries but {kind}_x has '
                             f'{len(xs)}')
    return cfg


def config_fields() -> tuple[str, ...]:
    """Names of the parameters held by :class:`RunConfig` (all but ``extra``)."""
    return tuple(f.name for f in fields(RunConfig) if f.name != 'extra')

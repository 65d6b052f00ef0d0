"""``hydroelastic_node``: the coupled rigid–elastic stepper behind ROS 2 topics (DESIGN.md §5).

    hydroelastic_node [--tick publish|step] [--executor events|single]
                      --ros-args [--params-file node.yaml] [-p name:=value] [-r __ns:=/veh1]

The node wires; :class:`~hydroelastic_ros.core.runner.Runner` computes. Topics (relative, so a
namespace works): subscribes ``cmd_wrench`` (geometry_msgs/WrenchStamped, body frame, at the
thrust point); publishes ``odom``, ``pose``, ``modal_state``, ``tip_deflection`` at
``publish_rate_hz`` (the output of step k stamped t_k = t0 + k·dt) and ``/diagnostics`` at 1 Hz;
service ``~/reset`` (std_srvs/Trigger).

Timing. Step k is due at t_k on the node clock (wall time, or /clock with ``use_sim_time``).
Each tick computes ``steps_due(now)`` and advances to it, so late ticks catch up and nothing
drifts. By default one timer ticks at the publish rate and takes ``steps_per_publish`` steps per
tick (``--tick step``: a timer at the integration rate, one step per tick); with sim time the
node steps on every /clock message instead. Both were measured by ``bench/bench_node.py``; the
publish-rate tick gives the same command-to-state latency (a command always waits for the next
publish step) at a fraction of the CPU. A command takes effect at the first step boundary after
its receipt; recorded with log time = that step's time and publish time = receipt time, so that
``hydroelastic_replay`` reproduces the live run step for step.

Start-up errors (unknown or out-of-range parameters, bad basis, existing recording) print one
line on stderr and exit with status 2.
"""
from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from collections import deque
from dataclasses import replace

import numpy as np

from ..cli.replay import METADATA_NAME
from ..core.config import SPEC_BY_NAME, SPECS, RunConfig, check_value, validate
from ..io.errors import HydroelasticError, ParameterError

NODE_NAME = 'hydroelastic_node'
ROS_OWN = ('use_sim_time', 'start_type_description_service')
OUTPUT_TOPICS = ('odom', 'pose', 'modal_state', 'tip_deflection')
DIAG_PERIOD_S = 1.0
FLUSH_PERIOD_S = 0.25
WARN_PERIOD_S = 1.0


def config_dict(cfg: RunConfig) -> dict:
    """JSON-able mapping of every configured value (the recording's ``parameters``)."""
    return cfg.as_dict()


class _Throttle:
    """At most one message per ``period`` seconds per key (steady time)."""

    def __init__(self, period: float = WARN_PERIOD_S):
        self.period = period
        self._last: dict[str, float] = {}

    def __call__(self, key: str) -> bool:
        now = time.monotonic()
        if now - self._last.get(key, -math.inf) >= self.period:
            self._last[key] = now
            return True
        return False


def _p99(values) -> float:
    return float(np.percentile(np.asarray(values), 99)) if len(values) else float('nan')


def _make_node_class():
    """Build the Node subclass lazily so that importing this module needs no rclpy."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    SetParametersResult)
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock as ClockMsg
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from ..core.runner import Runner
    from ..core.stepper import Stepper
    from ..io.basis import load_basis
    from ..io.mcap_io import McapWriter
    from ..io.messages import COMMAND_TYPE, OUTPUT_TYPES, output_messages
    from ..io.paths import default_basis_path

    ptype = {'double': Parameter.Type.DOUBLE, 'int': Parameter.Type.INTEGER,
             'bool': Parameter.Type.BOOL, 'string': Parameter.Type.STRING,
             'double_array': Parameter.Type.DOUBLE_ARRAY}

    def descriptor(spec, read_only: bool | None = None) -> ParameterDescriptor:
        d = ParameterDescriptor(name=spec.name, type=ptype[spec.kind].value,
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

    def stamp(msg_stamp, t_ns: int) -> None:
        msg_stamp.sec = t_ns // 1_000_000_000
        msg_stamp.nanosec = t_ns % 1_000_000_000

    class HydroelasticNode(Node):
        """The live node (see the module docstring). Raises HydroelasticError at start-up."""

        def __init__(self, *, tick: str = 'publish', node_name: str = NODE_NAME, **kwargs):
            super().__init__(node_name, automatically_declare_parameters_from_overrides=False,
                             **kwargs)
            self._throttle = _Throttle()
            self.writer = None
            cfg = self._config_from_overrides()
            basis_path = cfg.basis_file or str(default_basis_path())
            self.basis = load_basis(basis_path)          # BasisError on a bad file
            cfg = replace(cfg, basis_file=str(basis_path))
            try:
                stepper = Stepper(self.basis, cfg)
            except ValueError as exc:
                raise ParameterError(str(exc)) from None
            cfg = replace(cfg, thrust_point_x=stepper.thrust_x, tip_station_x=stepper.tip_x)
            stepper.config = cfg
            self.cfg = cfg
            self.stepper = stepper
            self._declare(cfg)
            self.add_on_set_parameters_callback(self._on_set_parameters)
            self.sim_time = bool(self.get_parameter('use_sim_time').value)
            self.tick_mode = tick
            self.names = stepper.mode_names
            self.spp = cfg.steps_per_publish
            f_max = float(np.max(stepper.omega)) / (2 * np.pi) if stepper.n_modes else 0.0
            if cfg.publish_rate_hz < 2 * f_max:
                self.get_logger().warn(
                    f'publish_rate_hz {cfg.publish_rate_hz:g} Hz is below twice the highest '
                    f'retained mode frequency ({f_max:.1f} Hz): modal_state and tip_deflection '
                    f'alias that mode; raise publish_rate_hz to >= {2 * f_max:.0f} Hz or limit '
                    f'max_mode_frequency_hz')

            # topics (relative names) and recording
            qos = QoSProfile(depth=10)
            self.pub = {'odom': self.create_publisher(Odometry, 'odom', qos),
                        'pose': self.create_publisher(PoseStamped, 'pose', qos),
                        'modal_state': self.create_publisher(JointState, 'modal_state', qos),
                        'tip_deflection': self.create_publisher(Vector3Stamped,
                                                                'tip_deflection', qos)}
            self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos)
            self.topic = {name: self.resolve_topic_name(name) for name in OUTPUT_TOPICS}
            self.cmd_topic = self.resolve_topic_name('cmd_wrench')
            self.diag_name = f'{self.get_fully_qualified_name()}: structural state'
            if cfg.record_path:
                self.writer = McapWriter(cfg.record_path)   # RecordingError if it exists
                self.writer.add_topic(self.cmd_topic, COMMAND_TYPE)
                for name in OUTPUT_TOPICS:
                    self.writer.add_topic(self.topic[name], OUTPUT_TYPES[name])
                self.writer.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
            self._raw_outputs = stepper.n_modes > 0   # serialize_message is exact then

            # preallocated messages
            self.m_odom, self.m_pose = Odometry(), PoseStamped()
            self.m_modal, self.m_tip = JointState(), Vector3Stamped()
            self.m_odom.header.frame_id = cfg.world_frame
            self.m_odom.child_frame_id = cfg.body_frame
            self.m_pose.header.frame_id = cfg.world_frame
            self.m_modal.header.frame_id = cfg.body_frame
            self.m_modal.name = list(self.names)
            self.m_tip.header.frame_id = cfg.body_frame
            self._serialize = serialize_message
            self._deserialize = deserialize_message
            self._Wrench = WrenchStamped

            # statistics
            self.runner: Runner | None = None
            self.steps_total = 0
            self.ticks = 0
            self.tick_overruns = 0       # tick work longer than the tick period
            self.step_overruns = 0       # ticks with more steps due than expected (catch-up)
            self.deadline_misses = 0     # publish step k emitted after t_k + publish period
            self.publishes = 0
            self.tick_work_max_s = 0.0   # longest tick (stepping + publishing) in the window
            self.nonfinite_resets = 0
            self.resets = 0
            self.latency_s: deque = deque(maxlen=1000)
            self._pending_latency: deque = deque()
            self._win = self._window_start()
            self._nonfinite = False
            self._error_in_window = False

            self.create_subscription(WrenchStamped, 'cmd_wrench', self._on_command,
                                     QoSProfile(depth=100), raw=True)
            self.create_service(Trigger, '~/reset', self._on_reset)
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(DIAG_PERIOD_S, self._publish_diagnostics, clock=steady)
            if self.writer is not None:
                self.create_timer(FLUSH_PERIOD_S, self.writer.flush, clock=steady)
            if self.sim_time:
                self.create_subscription(
                    ClockMsg, '/clock', self._on_clock,
                    QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
                self.tick_period_ns = None
            else:
                self._start(self.get_clock().now().nanoseconds)
                period = 1.0 / (cfg.publish_rate_hz if tick == 'publish'
                                else cfg.integration_rate_hz)
                self.tick_period_ns = int(round(period * 1e9))
                self.expected_steps = self.spp if tick == 'publish' else 1
                self.create_timer(period, self._on_timer)
            self._TimeMsg = Time
            self._DiagArray, self._DiagStatus, self._KV = DiagnosticArray, DiagnosticStatus, KeyValue
            self.get_logger().info(
                f'basis {self.basis.identity} ({stepper.n_modes} modes), '
                f'{cfg.integration_rate_hz:g} Hz integration, {cfg.publish_rate_hz:g} Hz '
                f'publish, tick={tick}, clock={"/clock" if self.sim_time else "wall"}'
                + (f', recording {cfg.record_path}' if self.writer else ''))

        # ------------------------------------------------------------ parameters
        def _config_from_overrides(self) -> RunConfig:
            overrides = dict(getattr(self, '_parameter_overrides', {}))
            values = {}
            for name, p in overrides.items():
                if name in ROS_OWN or name.startswith('qos_overrides.'):
                    continue
                values[name] = p.value
            try:
                cfg = validate(values)
            except ValueError as exc:
                raise ParameterError(str(exc)) from None
            # ints given for doubles are fine in a YAML file: hand rclpy the right type
            for name in values:
                spec = SPEC_BY_NAME[name]
                v = getattr(cfg, name)
                if spec.kind == 'double':
                    self._parameter_overrides[name] = Parameter(name, Parameter.Type.DOUBLE,
                                                                float(v))
                elif spec.kind == 'double_array':
                    self._parameter_overrides[name] = Parameter(
                        name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in v])
            return cfg

        def _declare(self, cfg: RunConfig) -> None:
            for spec in SPECS:
                v = getattr(cfg, spec.name)
                if spec.kind == 'double_array':
                    v = [float(x) for x in v]
                    if not v:   # an empty array cannot carry its type: set it, then lock it
                        self.declare_parameter(spec.name, Parameter.Type.DOUBLE_ARRAY,
                                               descriptor(spec, read_only=False))
                        self.set_parameters([Parameter(spec.name, Parameter.Type.DOUBLE_ARRAY,
                                                       [])])
                        self.set_descriptor(spec.name, descriptor(spec))
                        continue
                elif spec.kind == 'double':
                    v = float(v)
                self.declare_parameter(spec.name, v, descriptor(spec))

        def _on_set_parameters(self, params) -> SetParametersResult:
            changes = {}
            for p in params:
                spec = SPEC_BY_NAME.get(p.name)
                if spec is None:
                    if p.name in ROS_OWN:
                        if p.name == 'use_sim_time' and bool(p.value) != self.sim_time:
                            return SetParametersResult(
                                successful=False,
                                reason='use_sim_time: can only be set at start-up')
                        continue
                    return SetParametersResult(successful=False,
                                               reason=f'{p.name}: unknown parameter')
                value = p.value
                if spec.kind == 'double' and isinstance(value, int) and not isinstance(value,
                                                                                       bool):
                    value = float(value)
                try:
                    changes[p.name] = check_value(spec, value)
                except ValueError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
            if 'tip_station_x' in changes:
                x = np.asarray(self.basis.nodes_x)
                v = changes['tip_station_x']
                if not x[0] - 1e-9 <= v <= x[-1] + 1e-9:
                    return SetParametersResult(
                        successful=False, reason=f'tip_station_x: {v:g} m is outside the body '
                        f'[{x[0]:g}, {x[-1]:g}] m (body frame)')
            if changes:
                self._apply_changes(changes)
            return SetParametersResult(successful=True)

        def _apply_changes(self, changes: dict) -> None:
            """Run-time changes of the writable parameters (not reproduced by a replay of a
            recording made before them: they are logged)."""
            if not hasattr(self, 'cfg'):
                return
            cfg = replace(self.cfg, **changes)
            self.cfg = cfg
            self.stepper.config = cfg
            if 'tip_station_x' in changes:
                self.stepper.set_tip_station(cfg.tip_station_x)
            if self.runner is not None:
                pol = self.runner.policy
                pol.command_timeout_s = cfg.command_timeout_s
                pol.max_force_n = cfg.max_force_n
                pol.max_torque_nm = cfg.max_torque_nm
            self.get_logger().info(f'parameters changed: {changes}')

        # ------------------------------------------------------------ time and stepping
        def _start(self, t0_ns: int) -> None:
            self.runner = Runner(self.stepper, t0_ns=t0_ns)
            self._emitted_step = -1
            self.t0_ns = int(t0_ns)
            if self.writer is not None:
                self.writer.add_metadata(METADATA_NAME, {
                    't0_ns': str(self.t0_ns), 'source': NODE_NAME,
                    'node': self.get_fully_qualified_name(),
                    'basis_file': str(self.cfg.basis_file),
                    'basis_sha256': self.basis.sha256,
                    'parameters': json.dumps(config_dict(self.cfg)),
                    'clock': 'sim' if self.sim_time else 'wall'})

        def _on_clock(self, msg) -> None:
            t = int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)
            self._sim_now_ns = t
            if self.runner is None:
                self._start(t)
            self._tick(t, expected=None)

        def _now_ns(self) -> int | None:
            if self.sim_time:
                return getattr(self, '_sim_now_ns', None)
            return self.get_clock().now().nanoseconds

        def _on_timer(self) -> None:
            self._tick(self.get_clock().now().nanoseconds, expected=self.expected_steps)

        def _tick(self, now_ns: int, expected: int | None) -> None:
            r = self.runner
            w0 = time.perf_counter()
            k = r.steps_due(now_ns)
            n = k - r.state.step
            if n < 0:   # time went backwards (sim clock restarted): start over from here
                self.get_logger().warn('clock went backwards; resetting to the initial state')
                self._start(now_ns)
                return
            try:
                r.advance_to(k, self._emit)
                r.emit_current(self._emit)
            except (ValueError, ArithmeticError) as exc:   # the stepper refuses a diverged state
                self._nonfinite = True
                self._nonfinite_reason = str(exc)
            self.ticks += 1
            self.steps_total += n
            if self._nonfinite:
                self._nonfinite = False
                self.nonfinite_resets += 1
                self._error_in_window = True
                self.get_logger().error(
                    'the state went non-finite; reset to the initial state (nothing non-finite '
                    f'was published): {getattr(self, "_nonfinite_reason", "non-finite output")}')
                self._nonfinite_reason = 'non-finite output'
                r.reset()
                self._emitted_step = -1
            work = time.perf_counter() - w0
            if work > self.tick_work_max_s:
                self.tick_work_max_s = work
            if expected is not None:
                if n > expected:
                    self.step_overruns += 1
                if work * 1e9 > self.tick_period_ns:
                    self.tick_overruns += 1
            if r.policy.timed_out and self._throttle('timeout'):
                age = r.policy.age(k * r.dt_ns * 1e-9)
                self.get_logger().warn(
                    f'no command for {age:.3f} s (> command_timeout_s '
                    f'{self.cfg.command_timeout_s:g} s): holding zero wrench')

        def _emit(self, k: int, t_ns: int, out) -> None:
            if self._nonfinite:
                return
            vals = np.concatenate([out.p, out.q, out.nu, out.eta, out.eta_dot,
                                   out.generalized_force, out.tip_deflection])
            if not np.all(np.isfinite(vals)):
                self._nonfinite = True
                return
            self._emitted_step = k
            p, q, nu, tip = (vals[0:3].tolist(), vals[3:7].tolist(), vals[7:13].tolist(),
                             vals[-3:].tolist())
            o, ps, ms, td = self.m_odom, self.m_pose, self.m_modal, self.m_tip
            for h in (o.header, ps.header, ms.header, td.header):
                stamp(h.stamp, t_ns)
            pos, ori = o.pose.pose.position, o.pose.pose.orientation
            pos.x, pos.y, pos.z = p
            ori.x, ori.y, ori.z, ori.w = q
            ps.pose = o.pose.pose
            lin, ang = o.twist.twist.linear, o.twist.twist.angular
            lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = nu
            ms.position = out.eta.tolist()
            ms.velocity = out.eta_dot.tolist()
            ms.effort = out.generalized_force.tolist()
            v = td.vector
            v.x, v.y, v.z = tip
            msgs = (o, ps, ms, td)
            for name, m in zip(OUTPUT_TOPICS, msgs):
                self.pub[name].publish(m)
            wall = time.time_ns()
            self.publishes += 1
            if not self.sim_time and wall > t_ns + self.spp * self.runner.dt_ns:
                self.deadline_misses += 1
            while self._pending_latency and self._pending_latency[0][0] <= k:
                self.latency_s.append((wall - self._pending_latency.popleft()[1]) * 1e-9)
            if self.writer is not None:
                if self._raw_outputs:
                    for name, m in zip(OUTPUT_TOPICS, msgs):
                        self.writer.write_raw(self.topic[name], self._serialize(m), t_ns, wall)
                else:
                    dicts = output_messages(t_ns, out, self.names, world=self.cfg.world_frame,
                                            body=self.cfg.body_frame)
                    for name in OUTPUT_TOPICS:
                        self.writer.write(self.topic[name], dicts[name], t_ns, wall)

        # ------------------------------------------------------------ commands, services
        def _on_command(self, raw: bytes) -> None:
            now = self._now_ns()
            wall = time.time_ns()
            if self.runner is None or now is None:
                if self._throttle('noclock'):
                    self.get_logger().warn('command before the first /clock message: dropped')
                return
            try:
                msg = self._deserialize(raw, self._Wrench)
            except Exception:  # noqa: BLE001 - a malformed message is dropped, not fatal
                if self._throttle('malformed'):
                    self.get_logger().warn('malformed cmd_wrench message dropped')
                return
            f, m = msg.wrench.force, msg.wrench.torque
            r = self.runner
            if r.step_at_or_after(now) <= self._emitted_step:
                # the output of that step is already published with the previous command:
                # the command takes effect at the next boundary (and is recorded so)
                now = r.t_of(self._emitted_step) + 1
            applied = r.submit(msg.header.frame_id, (f.x, f.y, f.z, m.x, m.y, m.z), now)
            if self.writer is not None:
                self.writer.write_raw(self.cmd_topic, raw, applied.t_ns, now)
            if applied.wrench is not None:
                self._pending_latency.append((applied.step, wall))
            st = applied.status
            if st == 'nonfinite' and self._throttle('nonfinite'):
                self.get_logger().warn('cmd_wrench with NaN/Inf rejected (previous command '
                                       f'held); {self.runner.policy.stats.rejected_nonfinite} '
                                       f'so far')
            elif st == 'frame' and self._throttle('frame'):
                self.get_logger().warn(
                    f'cmd_wrench in frame {msg.header.frame_id!r} rejected: expected '
                    f'{self.cfg.body_frame!r} or empty; '
                    f'{self.runner.policy.stats.rejected_frame} so far')
            elif st == 'clamped' and self._throttle('clamped'):
                self.get_logger().warn(
                    f'cmd_wrench beyond max_force_n {self.cfg.max_force_n:g} N / max_torque_nm '
                    f'{self.cfg.max_torque_nm:g} N m clamped; '
                    f'{self.runner.policy.stats.clamped} so far')

        def _on_reset(self, request, response):
            if self.runner is None:
                response.success = False
                response.message = 'not started (no /clock yet)'
                return response
            t = self.runner.t_of(self.runner.state.step)
            self.runner.reset()
            self._emitted_step = -1
            self._pending_latency.clear()
            self.resets += 1
            if self.writer is not None:   # a replay does not reproduce resets: say so
                self.writer.add_metadata(f'{METADATA_NAME}.reset', {'t_ns': str(t)})
            response.success = True
            response.message = f'reset to the initial state at t = {t} ns'
            self.get_logger().info(response.message)
            return response

        # ------------------------------------------------------------ diagnostics
        def _window_start(self) -> dict:
            r = getattr(self, 'runner', None)
            st = r.policy.stats if r is not None else None
            return {'wall': time.monotonic(),
                    'step_time_ns': r.t_of(r.state.step) if r is not None else None,
                    'rejected': st.rejected if st else 0}

        def _publish_diagnostics(self) -> None:
            DS = self._DiagStatus
            r = self.runner
            win, self._win = self._win, self._window_start()
            tick_max, self.tick_work_max_s = self.tick_work_max_s, 0.0
            status = DS(name=self.diag_name, hardware_id=self.basis.identity)
            kv = []
            if r is None:
                status.level = DS.WARN
                status.message = 'waiting for /clock'
            else:
                st = r.policy.stats
                wall = self._win['wall'] - win['wall']
                sim = (self._win['step_time_ns'] - win['step_time_ns']) * 1e-9 \
                    if win['step_time_ns'] is not None else float('nan')
                rtf = sim / wall if wall > 0 else float('nan')
                t_k = r.t_of(r.state.step)
                age = r.policy.age((r.state.step * r.dt_ns) * 1e-9)
                lat = list(self.latency_s)      # the last (up to) 1000 commands
                new_rej = st.rejected - win['rejected']
                kv = [('real_time_factor', f'{rtf:.4f}'), ('step', str(r.state.step)),
                      ('step_time_s', f'{t_k * 1e-9:.6f}'),
                      ('steps_total', str(self.steps_total)), ('ticks', str(self.ticks)),
                      ('tick_overruns', str(self.tick_overruns)),
                      ('step_overruns', str(self.step_overruns)),
                      ('deadline_misses', str(self.deadline_misses)),
                      ('tick_work_max_ms', f'{tick_max * 1e3:.3f}'),
                      ('publishes', str(self.publishes)),
                      ('command_age_s', 'none' if age is None else f'{age:.4f}'),
                      ('command_timed_out', str(r.policy.timed_out).lower()),
                      ('commands_received', str(st.received)),
                      ('commands_accepted', str(st.accepted)),
                      ('commands_clamped', str(st.clamped)),
                      ('commands_rejected_nonfinite', str(st.rejected_nonfinite)),
                      ('commands_rejected_frame', str(st.rejected_frame)),
                      ('command_timeouts', str(st.timeouts)),
                      ('latency_p99_ms', f'{_p99(lat) * 1e3:.3f}'),   # receipt to publish
                      ('latency_samples', str(len(lat))),
                      ('latency_max_ms', f'{max(lat) * 1e3:.3f}' if lat else 'nan'),
                      ('nonfinite_resets', str(self.nonfinite_resets)),
                      ('resets', str(self.resets)),
                      ('peak_tip_deflection_m', f'{r.peak_tip:.6e}'),
                      ('basis', self.basis.identity), ('basis_file', str(self.cfg.basis_file)),
                      ('modes', str(self.stepper.n_modes)),
                      ('clock', 'sim' if self.sim_time else 'wall'),
                      ('tick', 'clock' if self.sim_time else self.tick_mode)]
                problems = []
                level = DS.OK
                if self._error_in_window:
                    self._error_in_window = False
                    level = DS.ERROR
                    problems.append('state went non-finite: reset')
                if r.policy.timed_out:
                    problems.append('command timed out: zero wrench')
                if self.basis.wetted_fraction >= 1.0 and r.state.p[2] > 0.0:
                    # the free surface is z = 0 (DESIGN §2); this basis is fully submerged
                    problems.append('body origin above the free surface: the submerged basis '
                                    'no longer applies')
                if new_rej > 0:
                    problems.append(f'{new_rej} commands rejected')
                if level == DS.OK and problems:
                    level = DS.WARN
                status.level = level
                status.message = '; '.join(problems) if problems else 'running'
            status.values = [self._KV(key=k, value=v) for k, v in kv]
            arr = self._DiagArray(status=[status])
            now = self.get_clock().now().nanoseconds
            stamp(arr.header.stamp, now)
            self.diag_pub.publish(arr)
            if self.writer is not None and not self.writer.finished:
                self.writer.write_raw('/diagnostics', self._serialize(arr), now,
                                      time.time_ns())

        # ------------------------------------------------------------ shutdown
        def finish_recording(self) -> None:
            if self.writer is not None:
                self.writer.finish()

        def destroy_node(self):
            try:
                self.finish_recording()
            finally:
                return super().destroy_node()

    return HydroelasticNode


_NODE_CLASS = None


def node_class():
    """The :class:`HydroelasticNode` class (rclpy is imported on first use)."""
    global _NODE_CLASS
    if _NODE_CLASS is None:
        _NODE_CLASS = _make_node_class()
    return _NODE_CLASS


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='hydroelastic_node', description=__doc__.split('\n')[0])
    p.add_argument('--tick', choices=('publish', 'step'), default='publish',
                   help='timer at the publish rate stepping steps_per_publish steps per tick '
                   '(default), or at the integration rate stepping once per tick')
    p.add_argument('--executor', choices=('events', 'single'), default='events',
                   help='rclpy EventsExecutor (default; about a third of the CPU) or the '
                   'SingleThreadedExecutor')
    return p


def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    args = _parser().parse_args(remove_ros_args(args=argv)[1:])
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    # SIGINT and SIGTERM end the spin loop below; the recording is finished in `finally`
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    node = None
    code = 0
    try:
        try:
            node = node_class()(tick=args.tick)
        except HydroelasticError as exc:
            print(f'{NODE_NAME}: {exc}', file=sys.stderr)
            return 2
        if args.executor == 'events':
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        executor.add_node(node)
        import gc
        gc.collect()
        gc.freeze()   # the start-up objects (basis, stepper, messages) never need scanning
        try:
            # EventsExecutor.spin() and spin_once() without a timeout (rclpy 7.1.6 wheels)
            # neither fire timers nor return on shutdown, and burn a core: spin in slices
            while rclpy.ok() and not stop:
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
    except HydroelasticError as exc:   # e.g. a recording that can no longer be written
        print(f'{NODE_NAME}: {exc}', file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            try:
                node.destroy_node()
            except HydroelasticError as exc:
                print(f'{NODE_NAME}: {exc}', file=sys.stderr)
                code = 1
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())

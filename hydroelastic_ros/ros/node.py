"""
``hydroelastic_node``: the coupled rigid-elastic stepper behind ROS 2 topics.

    hydroelastic_node [--publish-on-command auto|on|off] [--native-publish auto|off]
                      --ros-args [--params-file node.yaml] [-p name:=value] [-r __ns:=/veh1]

The node wires; :class:`~hydroelastic_ros.core.runner.Runner` computes (doc/design.md §5).
Topics (relative, so a namespace works): subscribes ``cmd_wrench`` (geometry_msgs/WrenchStamped,
body frame, at the thrust point); publishes the outputs of :data:`..io.messages.OUTPUTS`
(``odom``, ``pose``, ``modal_state``, ``tip_deflection``) at ``publish_rate_hz`` (the output of
step k stamped t_k = t0 + k dt), the structural topics of :mod:`..io.structural_topics`
(``loads/<station>``, ``sensor/<station>``, ``body_markers``, and ``/tf`` when tf2_msgs is
importable) and ``/diagnostics`` at 1 Hz; service ``~/reset`` (std_srvs/Trigger).

The outputs are published as CDR bytes from the fixed-layout encoders of
:mod:`..io.cdr_fast`, the same bytes the recording and the replay write.

Threads (doc/realtime.md). Step k is due at t_k on the node clock (wall time, or /clock with
``use_sim_time``). A dedicated stepping thread steps and publishes; the rclpy executor thread
only runs the subscriptions, the services, the parameter callbacks and the 1 Hz diagnostics.
The stepping thread sleeps to absolute deadlines: the time of the next output step
(:meth:`~..core.runner.Runner.next_output_step`),
or, with sim time, until the next /clock message, which drives each step. At each wake-up it
advances to ``steps_due(now)``, so a late wake-up catches up and nothing drifts. With the wall
clock, between two events a C thread does that instead
(:mod:`.native_step`: it steps, encodes the subscribed outputs and publishes them through rcl);
the stepping thread books what it published every 0.25 s and takes over for every other event.

Commands. The C thread takes ``cmd_wrench`` itself (an rcl subscription no executor waits on)
and applies each command it can (accepted or clamped by the policy's rules) at once; every
other message goes to the stepping thread. Where the C thread cannot open its own
subscription, the executor's callback takes the command: it hands a valid one to the running C
thread.
A command neither takes goes, with its receipt time, into a single latest-wins slot, and the
stepping thread takes it before stepping. Either way the
command takes effect at the first step boundary at or after its receipt, and is recorded with
log time = that step's time and publish time = receipt time, so that ``hydroelastic_replay``
reproduces the live run step for step. With ``--publish-on-command on`` (the default with the
wall clock; ``auto`` turns it off with /clock, where the clock's cadence sets the latency) the
output of the step at which a command takes effect is published at once, not at the next
publish step: the runner's output-step rule, which the recording names and the replay follows.
Parameter changes and ``~/reset`` take the stepping lock, so they land between steps.

Resets. ``~/reset`` starts a new epoch (see :mod:`..core.runner`): its reply, /diagnostics
(``reset_epoch``, ``epoch_start_ns``) and the recording (a ``hydroelastic_ros.reset`` metadata
record) give the epoch's start time; every output stamped at or after it is from the initial
state on. A state that goes non-finite is reset by the runner's policy, the same in a replay.

Start-up errors (unknown or out-of-range parameters, bad basis, existing recording) print one
line on stderr and exit with status 2.
"""
from __future__ import annotations

import argparse
from collections import deque
from dataclasses import replace
import gc
import signal
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, UnsupportedEventTypeError
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger

from .native_step import open_native_stepper
from .parameters import (check_changes, declare, message_class, parameter_value, read_config,
                         STATION_PARAMETERS)
from ..cli import OneLineParser
from ..core.commands import ACCEPTED, CLAMPED
from ..core.config import check_value, SPEC_BY_NAME
from ..core.exit_stepper import ExitStepper, make_runner
from ..core.runner import Runner, state_is_finite
from ..core.state import Outputs, State
from ..core.stepper import Stepper
from ..core.structural import check_stations
from ..core.vehicle_loads import TERMS as LOAD_TERMS
from ..io.cdr_fast import decode_wrench, output_encoder, WrenchEncoder
from ..io.errors import HydroelasticError, ParameterError
from ..io.exit_topics import ExitTopics, is_family, load_model
from ..io.mcap_io import McapWriter
from ..io.messages import COMMAND_TYPE, OUTPUTS
from ..io.params import NODE_NAME
from ..io.paths import default_basis_path
from ..io.recording import METADATA_NAME, RESET_METADATA_NAME, run_metadata
from ..io.structural_msgs import MARKER_TOPIC, TF_TOPIC
from ..io.structural_topics import StructuralTopics

DIAG_PERIOD_S = 1.0
FLUSH_PERIOD_S = 0.25
NATIVE_BOOK_NS = 250_000_000   # native stepping: the Python thread books its rows this often
NATIVE_LAG_NS = 1_000_000       # ... and a station or marker step's this long after its time
WARN_PERIOD_S = 1.0
LATENCY_KEPT = 1000          # commands in the latency statistics
SWITCH_INTERVAL_S = 0.0005   # GIL hand-over bound: the stepping thread waits at most this long
JOIN_TIMEOUT_S = 5.0
PENDING_KEPT = 10_000        # commands waiting for their first published effect


def _decode_command(raw: bytes) -> tuple[str, tuple] | None:
    """Return (frame_id, wrench) of a serialized WrenchStamped (None: malformed)."""
    fast = decode_wrench(raw)
    if fast is not None:
        return fast[0], fast[1]
    try:
        msg = deserialize_message(raw, WrenchStamped)
    except Exception:  # noqa: B902 - a malformed message is dropped, not fatal
        return None
    f, m = msg.wrench.force, msg.wrench.torque
    return msg.header.frame_id, (f.x, f.y, f.z, m.x, m.y, m.z)


def _stamp(msg_stamp, t_ns: int) -> None:
    msg_stamp.sec = t_ns // 1_000_000_000
    msg_stamp.nanosec = t_ns % 1_000_000_000


class HydroelasticNode(Node):
    """The live node (see the module docstring). Raises HydroelasticError at start-up."""

    def __init__(self, *, publish_on_command: str = 'auto',
                 native_publish: str = 'auto', command_intake: str = 'native',
                 node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, automatically_declare_parameters_from_overrides=True,
                         **kwargs)
        self._outlets: dict = {}
        self._always_subscribed: set[str] = set()
        # the stepping lock: held by the stepping thread for a whole tick, taken by the
        # executor for parameter changes, ~/reset and the diagnostics snapshot
        self._lock = threading.Lock()
        cfg = read_config(self)
        basis_path = cfg.basis_file or str(default_basis_path())
        self.basis = load_model(basis_path)          # BasisError on a bad file
        self.family = is_family(self.basis)          # a basis family: water exit and entry
        cfg = replace(cfg, basis_file=str(basis_path))
        if self.family and cfg.debug_wrenches:
            raise ParameterError('debug_wrenches: not available on a basis family run')
        try:
            self.stepper = (ExitStepper if self.family else Stepper)(self.basis, cfg)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        # the stepper resolves the stations and the clamps derived from the body
        self.cfg = replace(self.stepper.config, thrust_point_x=self.stepper.thrust_x,
                           tip_station_x=self.stepper.tip_x)
        self.stepper.config = self.cfg
        try:
            self.structural = StructuralTopics(self.stepper, world=self.cfg.world_frame,
                                               body=self.cfg.body_frame)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.exit_topics = ExitTopics(self.stepper) if self.family else None
        self.parameter_refusals = 0
        self.parameter_refusal = ''
        declare(self, self.cfg)
        self.add_pre_set_parameters_callback(self._before_set_parameters)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        self.publish_on_command = (publish_on_command == 'on'
                                   or (publish_on_command == 'auto' and not self.sim_time))
        self.spp = self.cfg.steps_per_publish
        self._warn_aliasing()

        # topics, encoders and recording
        qos = QoSProfile(depth=10)
        self.encoder = output_encoder(self.stepper.mode_names, world=self.cfg.world_frame,
                                      body=self.cfg.body_frame)
        # which output topics have a subscriber (matched events): without a recording, a
        # topic that nobody takes is neither encoded nor published (io/structural_topics.py)
        self.subscribed: dict[str, bool] = {}
        self.pub = {o.name: self._publisher(message_class(o.msg_type), o.name, qos)
                    for o in OUTPUTS}
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos)
        # one WrenchStamped per load term, for tuning (off by default: not in the hot path)
        self.debug_pub = ({term: self.create_publisher(WrenchStamped, f'~/debug/{term}', qos)
                           for term in LOAD_TERMS} if self.cfg.debug_wrenches else {})
        self.debug_encoder = WrenchEncoder(self.cfg.body_frame)
        self.topic = {o.name: self.resolve_topic_name(o.name) for o in OUTPUTS}
        self.struct_topic = {}
        for name, _ in self.structural.topics():
            try:
                self.struct_topic[name] = self.resolve_topic_name(name)
            except RuntimeError as exc:      # rcl: too long, or not a valid name
                raise ParameterError(f'station topic {name[:60]!r}'
                                     f'{"..." if len(name) > 60 else ""} (from '
                                     f'load_station_names/sensor_station_names): '
                                     f'{_rcl_reason(exc)}') from None
        exit_names = self.exit_topics.topics() if self.family else ()
        self.exit_topic = {name: self.resolve_topic_name(name) for name, _ in exit_names}
        self.exit_pub = {name: self._publisher(message_class(typ), name, qos)
                         for name, typ in exit_names}
        self.cmd_topic = self.resolve_topic_name('cmd_wrench')
        self.diag_name = f'{self.get_fully_qualified_name()}: structural state'
        self.writer: McapWriter | None = None
        if self.cfg.record_path:
            self.writer = McapWriter(self.cfg.record_path)   # RecordingError if it exists
            self.writer.add_topic(self.cmd_topic, COMMAND_TYPE)
            for o in OUTPUTS:
                self.writer.add_topic(self.topic[o.name], o.msg_type)
            for name, typ in self.structural.topics():
                self.writer.add_topic(self.struct_topic[name], typ)
            for name, typ in (self.exit_topics.topics() if self.family else ()):
                self.writer.add_topic(self.exit_topic[name], typ)
            self.writer.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
        # the structural topics (io/structural_topics.py); /tf needs tf2_msgs to publish
        tf_class = None
        try:
            tf_class = message_class('tf2_msgs/msg/TFMessage')
        except (ImportError, AttributeError):
            self.get_logger().warn('tf2_msgs is not importable: not publishing /tf (it is '
                                   'still recorded, with the schema this package ships)')
        self.struct_pub = {}
        for name, typ in self.structural.topics():
            if typ == 'tf2_msgs/msg/TFMessage':
                if tf_class is not None:
                    self.struct_pub[name] = self._publisher(tf_class, name, qos)
            else:
                self.struct_pub[name] = self._publisher(message_class(typ), name, qos)
        # with native stepping: /tf published by the C thread (every output step), the
        # station topics and the markers by the Python thread from its rows
        self._tf_plan = (self.structural.tf_encoder.native_plan()
                         if TF_TOPIC in self.struct_pub else None)
        self._booked_live = (tuple(self.structural.station_topics),
                             (MARKER_TOPIC,) if MARKER_TOPIC in self.struct_pub else ())

        # time and statistics (the runner exists once the clock has started)
        self.runner: Runner | None = None
        self.t0_ns: int | None = None
        self.sim_now_ns: int | None = None
        self.emitted_step = -1
        self.steps_total = 0
        self.ticks = 0
        self.tick_overruns = 0       # tick work longer than the tick period
        self.step_overruns = 0       # ticks with more steps due than expected (catch-up)
        self.deadline_misses = 0     # publish step k emitted after t_k + publish period
        self.publishes = 0
        self.tick_work_max_s = 0.0   # longest tick (stepping + publishing) in the window
        self.resets = 0
        self.nonfinite_before = 0    # non-finite resets of runners replaced by a restart
        self.nonfinite_seen = 0      # non-finite resets already logged
        self.tick_errors = 0
        self.clock_restarts = 0      # /clock went backwards: a new run from the initial state
        self.error_in_window = False
        self.latency_s: deque = deque(maxlen=LATENCY_KEPT)
        self.pending_latency: deque = deque(maxlen=PENDING_KEPT)   # (t_effect_ns, wall_ns)
        self.window = self._window_start()

        # the command slot (latest wins) and the stepping thread's wake-up
        self._slot_lock = threading.Lock()
        self._slot: tuple[bytes, int, int] | None = None   # (raw, receipt node time, wall)
        self.commands_superseded = 0     # valid, replaced in the slot before it was taken
        # malformed or rejected commands replaced in the slot: counted under their reason
        self.superseded_rejected = {'nonfinite': 0, 'frame': 0, 'malformed': 0}
        self.commands_malformed = 0      # undecodable, taken from the slot
        # the doorbell: a lock held while nobody rings; the stepping thread sleeps in
        # acquire(timeout=...) until the deadline or a release (a C-level binary semaphore)
        self._bell = threading.Lock()
        self._bell.acquire()
        self._stop = threading.Event()
        self.fatal: HydroelasticError | None = None        # raised by main()
        self.tick_period_ns = int(round(1e9 / self.cfg.publish_rate_hz))

        self.create_service(Trigger, '~/reset', self._on_reset)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DIAG_PERIOD_S, self._publish_diagnostics, clock=steady)
        # a full collection takes about 20 ms here: done before the run's clock starts, not
        # while the stepping thread keeps its deadlines (five late publishes at each start);
        # main() freezes what is left (gc.freeze), a process-wide choice that is not the node's
        gc.collect()
        if self.sim_time:
            self.create_subscription(
                ClockMsg, '/clock', self._on_clock,
                QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        else:
            self._start(self.get_clock().now().nanoseconds)
        self.native_publish = native_publish
        self._ptr = {name: pub.handle.pointer for name, pub in self._outlets.items()}
        # a C thread steps and publishes between two events
        # (ros/native_step.py); not with /clock, a basis family or the debug wrenches
        self.native = None
        self._native_wrenches: list = []   # (from step, wrench) it holds, in order
        self._native_plans: dict = {}   # topics -> OutputEncoder.native_plan
        self._native_unbooked = None    # rows drained, booked after the next publish
        self._native_commands: list = []   # (step, wrench) given to it, not adopted yet
        self._native_limit: int | None = None   # the step it stops before (timeout)
        self.native_publishes = 0       # output steps it published
        if native_publish != 'off' and not (
                self.sim_time or self.family or self.debug_pub):
            self.native, why = open_native_stepper(self.stepper)
            if self.native is None:
                self.get_logger().info(f'stepping in Python only: {why}')
        # cmd_wrench: taken by the C thread itself where it steps (no interpreter wake-up
        # before a command's step is published), else by the executor (_on_command)
        self._cmd_sub = self._cmd_guard = None
        self.intake = self.native is not None and command_intake == 'native' and \
            self._open_intake()
        if not self.intake:
            self.create_subscription(WrenchStamped, 'cmd_wrench', self._on_command,
                                     QoSProfile(depth=100), raw=True)
        self._ptr.update({('debug', t): p.handle.pointer for t, p in self.debug_pub.items()})
        self.stepping_thread = threading.Thread(target=self._run, name='hydroelastic_stepping',
                                                daemon=True)
        self.stepping_thread.start()
        self.get_logger().info(
            f'basis {self.basis.identity} ({self.stepper.n_modes} modes), '
            f'{self.cfg.integration_rate_hz:g} Hz integration, {self.cfg.publish_rate_hz:g} Hz '
            f'publish, publish_on_command={str(self.publish_on_command).lower()}, '
            f'native publishing={"on" if self.native else "off"}, '
            f'command intake={"native" if self.intake else "executor"}, '
            f'clock={"/clock" if self.sim_time else "wall"}'
            + (f', recording {self.cfg.record_path}' if self.writer else ''))

    # ------------------------------------------------------------ parameters
    def _publisher(self, msg_class, name: str, qos):
        """
        Create a publisher whose subscriber count ``self.subscribed[name]`` follows it.

        By the publisher's matched events, in the executor thread (read by the stepping
        thread), and again with every diagnostics update; if the middleware has no matched
        events, the topic counts as always subscribed.
        """
        def matched(info, name=name):
            self.subscribed[name] = info.current_count > 0

        try:
            pub = self.create_publisher(msg_class, name, qos, event_callbacks=(
                PublisherEventCallbacks(matched=matched)))
            self.subscribed[name] = pub.get_subscription_count() > 0
        except UnsupportedEventTypeError:
            pub = self.create_publisher(msg_class, name, qos)
            self.subscribed[name] = True
            self._always_subscribed.add(name)
        self._outlets[name] = pub
        return pub

    def _refresh_subscribed(self) -> None:
        """Re-read the subscriber counts (a matched event missed is corrected here)."""
        for name, pub in self._outlets.items():
            if name not in self._always_subscribed:
                self.subscribed[name] = pub.get_subscription_count() > 0

    def _open_intake(self) -> bool:
        """
        Let the C thread take cmd_wrench itself (True: it does).

        An rcl subscription of this node that no executor waits on (rclpy's own binding, so
        the QoS, the name's expansion and remapping are rclpy's), and a guard condition
        that wakes the thread; both live until :meth:`destroy_node`.
        """
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.type_support import check_is_valid_msg_type
        check_is_valid_msg_type(WrenchStamped)      # imports its type support
        try:
            with self.handle:
                sub = _rclpy.Subscription(self.handle, WrenchStamped, 'cmd_wrench',
                                          QoSProfile(depth=100).get_c_qos_profile())
            guard = _rclpy.GuardCondition(self.context.handle)
        except (RuntimeError, ValueError, AttributeError, TypeError) as exc:
            self.get_logger().info(f'commands taken by the executor: {exc}')
            return False
        if not self.native.intake(sub.pointer, guard.pointer, self.context.handle.pointer):
            sub.destroy_when_not_in_use()
            guard.destroy_when_not_in_use()
            self.get_logger().info('commands taken by the executor: rcl_wait not found')
            return False
        self._cmd_sub, self._cmd_guard = sub, guard
        return True

    def _close_intake(self) -> None:
        """Destroy the intake's subscription and guard (after the C thread is gone)."""
        for h in (self._cmd_sub, self._cmd_guard):
            if h is not None:
                h.destroy_when_not_in_use()
        self._cmd_sub = self._cmd_guard = None

    def _warn_aliasing(self) -> None:
        st = self.stepper
        f_max = float(np.max(st.omega)) / (2 * np.pi) if st.n_modes else 0.0
        if self.cfg.publish_rate_hz < 2 * f_max:
            self.get_logger().warn(
                f'publish_rate_hz {self.cfg.publish_rate_hz:g} Hz is below twice the highest '
                f'retained mode frequency ({f_max:.1f} Hz): modal_state and tip_deflection '
                f'alias that mode; raise publish_rate_hz to >= {2 * f_max:.0f} Hz or limit '
                f'max_mode_frequency_hz')

    def _before_set_parameters(self, params) -> list:
        """
        Note a run-time attempt on a station parameter (read-only) for /diagnostics.

        rclpy refuses it after this callback (the parameter is read-only); the reason shown
        names the parameter and, when the value is bad in itself, what is wrong with it.
        """
        for p in params:
            if p.name not in STATION_PARAMETERS:
                continue
            spec = SPEC_BY_NAME[p.name]
            why = 'read-only: stations are set at start-up'
            try:
                value = check_value(spec, parameter_value(spec, p.value))
                kind = p.name.rsplit('_', 1)[0]
                m = self.structural.outputs.model
                held = m.load_stations if kind == 'load_station' else m.sensor_stations
                names = value if p.name.endswith('_names') else [h.name for h in held]
                xs = value if p.name.endswith('_x') else [h.x for h in held]
                check_stations(kind, names, xs, self.basis.nodes_x)
            except ValueError as exc:
                why += f'; the value is also invalid: {exc}'
            self.parameter_refusals += 1
            self.parameter_refusal = f'{p.name} refused ({why})'
            self.get_logger().warn(self.parameter_refusal)
        return params

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes, refused = check_changes(params, self.sim_time)
        if refused is not None:
            return SetParametersResult(successful=False, reason=refused)
        if not changes:
            return SetParametersResult(successful=True)
        with self._lock:         # between two ticks of the stepping thread: never in a step
            self._native_take()
            if 'tip_station_x' in changes:
                try:
                    self.stepper.set_tip_station(changes['tip_station_x'])
                except ValueError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
            self._apply_changes(changes)
        self._ring()
        return SetParametersResult(successful=True)

    def _apply_changes(self, changes: dict) -> None:
        """
        Apply run-time changes of the writable parameters.

        They take effect at the next step boundary (the caller holds the stepping lock, so the
        stepping thread is between two ticks); ``initial_position`` and ``initial_rpy_deg`` at
        the next reset. A replay of a
        recording made before them does not reproduce them: they are logged.
        """
        self.structural.settle_stress()    # the stress of steps taken under the old values
        self.stepper.config = replace(self.cfg, **changes)
        cfg = self.cfg = self.stepper.config          # with the clamps resolved
        if 'deflection_scale' in changes:
            self.structural.deflection_scale = cfg.deflection_scale
        if self.runner is not None:
            pol = self.runner.policy
            pol.command_timeout_s = cfg.command_timeout_s
            pol.max_force_n = cfg.max_force_n
            pol.max_torque_nm = cfg.max_torque_nm
        self.get_logger().info(f'parameters changed: {changes}')

    # ------------------------------------------------------------ time and stepping
    def _start(self, t0_ns: int) -> None:
        if self.runner is not None:
            self.nonfinite_before += self.runner.nonfinite_resets
        self.runner = make_runner(self.stepper, t0_ns=t0_ns,
                                  publish_on_command=self.publish_on_command)
        self.emitted_step = -1
        self.nonfinite_seen = self.nonfinite_before
        self.pending_latency.clear()
        self.t0_ns = int(t0_ns)
        if self.writer is not None:
            self.writer.add_metadata(METADATA_NAME, run_metadata(
                t0_ns=self.t0_ns, source=NODE_NAME, basis_file=str(self.cfg.basis_file),
                basis_sha256=self.basis.sha256, parameters=self.cfg.as_dict(),
                publish_on_command=self.publish_on_command,
                node=self.get_fully_qualified_name(),
                clock='sim' if self.sim_time else 'wall'))

    def _on_clock(self, msg) -> None:
        self.sim_now_ns = int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)
        self._ring()

    def _now_ns(self) -> int | None:
        """
        Return the node clock's time: the last /clock message, or the system time.

        Without sim time the node clock (RCL_ROS_TIME) is the system time, CLOCK_REALTIME,
        which ``time.time_ns`` reads for a fiftieth of the cost of ``Clock.now``.
        """
        if self.sim_time:
            return self.sim_now_ns
        return time.time_ns()

    def _ring(self) -> None:
        """Wake the stepping thread (any thread may call it)."""
        g = self.native
        if self.intake and g is not None:       # it sleeps in NativeStepper.wait
            g.wake()
            return
        try:
            self._bell.release()
        except RuntimeError:     # already rung
            pass

    # ------------------------------------------------------------ the stepping thread
    def _run(self) -> None:
        """Tick, then sleep to the next deadline (or /clock message), until stopped."""
        next_flush = time.monotonic() + FLUSH_PERIOD_S
        try:
            while not self._stop.is_set():
                with self._lock:
                    deadline = None
                    if self.native is not None and self.native.armed:
                        deadline = self._native_wake()      # None: taken back
                    if deadline is None:
                        deadline = self._tick()
                        if self.native is not None and deadline is not None:
                            deadline = self._native_arm(deadline)
                    if self.writer is not None and time.monotonic() >= next_flush:
                        next_flush = time.monotonic() + FLUSH_PERIOD_S
                        self.writer.flush()
                # a ring after the tick took the slot leaves the bell open: no lost wake-up
                if deadline is None:                 # /clock: woken by the next message
                    self._bell.acquire(timeout=0.1)
                    continue
                if self.intake:           # woken by the C thread too: commands it passes on
                    if self.native.wait(deadline) & 2:
                        for raw, t in self.native.forwarded():
                            self._put_slot(raw, t, t)
                    continue
                wait = (deadline - time.time_ns()) * 1e-9
                if wait > 0:
                    self._bell.acquire(timeout=wait)
        except HydroelasticError as exc:   # the recording can no longer be written
            self.fatal = exc

    def stop_stepping(self) -> None:
        """Stop the stepping thread and wait for it (idempotent)."""
        self._stop.set()
        self._ring()
        if self.stepping_thread.is_alive() and \
                self.stepping_thread is not threading.current_thread():
            self.stepping_thread.join(JOIN_TIMEOUT_S)

    # ------------------------------------------------------------ native stepping
    def _native_topics(self) -> tuple[str, ...] | None:
        """
        Return the output topics to publish natively now; None if another one is taken.

        ``/tf`` is one of them (its transform is p and q). The station topics and the markers
        do not count: the Python thread publishes them from the C thread's rows, just after
        their steps (:meth:`_native_next_wake`).
        """
        names = self.encoder.topics + ((TF_TOPIC,) if self._tf_plan is not None else ())
        sub = self.subscribed
        stations, markers = self._booked_live
        if any(v and n not in names and n not in stations and n not in markers
               for n, v in sub.items()):
            return None          # an exit topic is taken
        return tuple(n for n in names if sub.get(n, False))

    def _live_structural(self) -> tuple[bool, bool]:
        """Return whether a station topic and whether the markers have a subscriber."""
        sub = self.subscribed
        stations, markers = self._booked_live
        return (any(sub.get(n, False) for n in stations),
                any(sub.get(n, False) for n in markers))

    def _native_arm(self, deadline: int) -> int:
        """
        After a Python tick: hand the steps to the next event to the C thread if it can.

        It can when the current step's output is emitted, no command is pending, the state
        is finite and only the output topics are taken; it stops before the publish step
        at or after the command timeout, which the Python thread then takes at its time.
        Returns when the Python thread wakes next.
        """
        r = self.runner
        if self._native_unbooked is not None:    # with the wrenches they were stepped with
            self._native_book()
        if r is None or r.state.step != r.emitted_step or r.has_pending or \
                not state_is_finite(r.state):
            return deadline
        topics = self._native_topics()
        if topics is None:
            return deadline
        k_to = r.timeout_step()
        nxt = (r.state.step // r.spp + 1) * r.spp
        if k_to is not None and k_to <= nxt:
            return deadline
        plan = self._native_plans.get(topics)
        if plan is None:
            plan = self._native_plans[topics] = self.encoder.native_plan(topics) + (
                [self._tf_plan] if TF_TOPIC in topics else [])
        w = r.current_wrench()
        if self.intake:
            pol = r.policy
            self.native.policy(pol.body_frame, pol.max_force_n, pol.max_torque_nm,
                               pol.command_timeout_s, self.publish_on_command)
        self.native.arm(r.state, w, t0_ns=r.t0_ns, dt_ns=r.dt_ns, spp=r.spp, k_limit=k_to,
                        plan=plan, pubs=[self._ptr[n] for n in topics])
        self._native_wrenches = [(r.state.step, w)]
        self._native_limit = k_to
        return self._native_next_wake()

    def _native_next_wake(self) -> int:
        """
        When the Python thread wakes next while the C thread steps.

        Every 0.25 s to book its rows; just after the next station or marker step if such a
        topic is taken (it publishes them from the rows); at the timeout's publish step.
        """
        wake = time.time_ns() + NATIVE_BOOK_NS
        stations, markers = self._live_structural()
        if stations or markers:
            r, o = self.runner, self.structural.outputs
            spp = r.spp
            k = (max(self.emitted_step, r.state.step) // spp + 1) * spp
            t_max = wake - NATIVE_LAG_NS
            while r.t_of(k) < t_max:
                if (stations and o.is_structural_step(k)) or (markers and o.is_marker_step(k)):
                    wake = r.t_of(k) + NATIVE_LAG_NS
                    break
                k += spp
        k_to = self._native_limit
        if k_to is not None:                 # the Python thread takes the timeout's step
            r = self.runner
            wake = min(wake, r.t_of(-(-k_to // r.spp) * r.spp))
        return wake

    def _native_wake(self) -> int | None:
        """
        Wake the Python thread while the C thread steps (under the lock).

        Books the rows published; takes the steps back (returns None: tick now) for a
        command, a change of the topics taken, the C thread stopped by itself (the timeout
        step, a non-finite state), else returns when to wake next.
        """
        g = self.native
        if self._slot is not None:      # a command: its output first, the rows after it
            self._native_take(book=False)
            return None
        if g.status()['idle'] or self._native_topics() != g.topics:
            self._native_take()
            return None
        self._native_book()
        return self._native_next_wake()

    def _native_take(self, book: bool = True) -> None:
        """
        Stop the C thread (under the lock): its state becomes the runner's, its rows booked.

        ``book=False``: the rows are booked by the next :meth:`_emit`, right after it
        publishes (a command's output goes first; on two cores the work right after a
        publish delays its delivery, doc/realtime.md), and in order before its own.
        """
        g = self.native
        if g is None or not g.armed:
            self._native_book()          # rows left from a stop without booking
            return
        if self._native_unbooked is not None:    # rows of an earlier stop, never overwritten
            self._native_book()
        last, at, _ = g.stop()
        self._native_unbooked = g.drain()
        self._native_book_commands()
        if book:
            self._native_book()
        r = self.runner
        if at > r.state.step:
            self.steps_total += at - r.state.step
            r.adopt(g.state(at), last)
        for k, w in self._native_commands:      # in order; applied if the state got there
            r.adopt_command(k, w, applied=k <= r.state.step)
        self._native_commands.clear()

    def _native_book(self) -> None:
        """Book the rows the C thread published: statistics, stress, the recording."""
        g = self.native
        if g is None:
            return
        if self._native_unbooked is not None:
            steps, walls, rows = self._native_unbooked
            self._native_unbooked = None
        else:
            steps, walls, rows = g.drain()
        # after the rows: a command applied at a step drained is in the log by now
        self._native_book_commands()
        n = steps.size
        if not n:
            return
        r = self.runner
        self.ticks += n
        self.native_publishes += n
        for i in range(n):
            step = int(steps[i])
            self._book_row(step, r.t_of(step), int(walls[i]), rows[i])
        r.note_peak(float(np.abs(rows[:, -3:]).max()))
        self.emitted_step = max(self.emitted_step, int(steps[-1]))
        work = g.status()['max_work_ns'] * 1e-9
        if work > self.tick_work_max_s:
            self.tick_work_max_s = work

    def _native_book_commands(self) -> None:
        """Book the commands the C thread took itself (the intake), in order."""
        g = self.native
        if g is None or not g.intake_on:
            return
        for raw, now, k, k_pub, clamped, w in g.taken():
            # no decoding again: only a rejected frame's warning names the frame, and the C
            # thread takes no such command
            self._native_booked(raw, now, now, '', np.array(w), k, k_pub,
                                CLAMPED if clamped else ACCEPTED)

    def _native_booked(self, raw: bytes, now: int, wall: int, frame_id: str, w: np.ndarray,
                       k: int, k_pub: int, status: str) -> None:
        """
        Book a command the C thread took at step ``k`` (``k_pub``: the last step published).

        Counted, recorded and timed as the slot path does; the runner adopts it when the
        Python thread takes over (:meth:`_native_take`).
        """
        r = self.runner
        self._native_limit = r.timeout_step_after((k * r.dt_ns) * 1e-9)
        r.policy.count(status)
        self._native_commands.append((k, w))
        self._native_wrenches.append((k, w))
        t_k = r.t_of(k)
        if self.writer is not None:     # as the slot path records it
            self.writer.write_raw(self.cmd_topic, raw, t_k, r.effect_time(now, k_pub))
        self.pending_latency.append((t_k, wall))
        self._warn_command(status, frame_id)

    def _book_row(self, step: int, t_ns: int, wall: int, row: np.ndarray) -> None:
        """
        Book one output step the C thread published at ``wall``; ``row`` its flat outputs.

        As :meth:`_emit` after its publishing: the statistics, the stress of a station
        step, the station topics and the markers that are taken (published now, a moment
        after the step), and with a recording every topic (the same encoders, so the same
        bytes).
        """
        self._published(t_ns, wall)
        writer = self.writer
        o = self.structural.outputs
        if writer is None and not o.is_structural_step(step) and not (
                o.is_marker_step(step) and self._live_structural()[1]):
            return
        k = self.stepper.n_modes
        width = 13 + 2 * k
        out = Outputs(p=row[0:3], q=row[3:7], nu=row[7:13], eta=row[13:13 + k],
                      eta_dot=row[13 + k:width], generalized_force=row[width:width + k],
                      tip_deflection=row[width + k:])
        if writer is not None:
            for name, b in self.encoder.encode(t_ns, out).items():
                writer.write_raw(self.topic[name], b, t_ns, wall)
        ws = self._native_wrenches
        while len(ws) > 1 and ws[1][0] <= step:      # the wrench held over the next step
            ws.pop(0)
        sub = self.subscribed
        for name, b in self.structural.encode_one(
                step, t_ns, out.p, out.q, out.nu, out.eta, out.eta_dot, ws[0][1],
                None if writer is not None else sub):
            if name != TF_TOPIC and sub.get(name, False):  # a station topic, the markers
                self.struct_pub[name].publish(b)
            if writer is not None:
                writer.write_raw(self.struct_topic[name], b, t_ns, wall)

    def _take_slot(self) -> tuple[bytes, int, int] | None:
        with self._slot_lock:
            slot, self._slot = self._slot, None
        return slot

    def _tick(self) -> int | None:
        """Take the command, step to now and publish; the next deadline (None: /clock)."""
        now_ns = self._now_ns()
        if now_ns is None:
            return None
        if self.runner is None:
            self._start(now_ns)
        r = self.runner
        w0 = time.perf_counter()
        slot = self._take_slot()
        k = r.steps_due(now_ns)
        if slot is not None:
            k_cmd = self._take_command(*slot)
            if k_cmd is not None and r.publish_on_command and not self.sim_time:
                # the command's step is computed at once, up to one step ahead of the clock:
                # its inputs are all known (a command received later takes effect at the next
                # boundary, Runner.effect_time), so its output is published without waiting
                k = max(k, k_cmd)
        n = k - r.state.step
        if n < 0 and not self.sim_time:
            # ahead of the wall clock by the steps of commands computed early (each command
            # takes effect after the last step published, Runner.effect_time): wait for it
            n, k = 0, r.state.step
        if n < 0:   # /clock went backwards (the simulation restarted): start over from here
            self.clock_restarts += 1
            self.get_logger().warn('/clock went backwards; resetting to the initial state')
            self._start(now_ns)
            return None
        try:
            r.advance_to(k, self._emit)
            r.emit_current(self._emit)
        except (ValueError, ArithmeticError) as exc:   # a stepper that refuses its state
            self._step_failed(exc)
        self.ticks += 1
        self.steps_total += n
        if self.nonfinite_before + r.nonfinite_resets != self.nonfinite_seen:
            self._note_nonfinite()
        self._tick_done(w0, n > self.spp, k)
        if self.sim_time:
            return None
        r = self.runner
        return r.t_of(max(r.next_output_step(), r.state.step + 1))

    def _published(self, t_ns: int, wall: int) -> None:
        """Count one published output step: deadline, latency of the commands it shows."""
        self.publishes += 1
        if not self.sim_time and wall > t_ns + self.spp * self.runner.dt_ns:
            self.deadline_misses += 1
        pend = self.pending_latency
        while pend and pend[0][0] <= t_ns:
            self.latency_s.append((wall - pend.popleft()[1]) * 1e-9)

    def _tick_done(self, w0: float, caught_up: bool, k: int) -> None:
        """
        Count a tick's work and overruns and warn of a command timeout.

        ``caught_up``: the tick stepped more than one period's steps (a late wake-up); ``k``:
        the step whose time the command's age is read at.
        """
        work = time.perf_counter() - w0
        if work > self.tick_work_max_s:
            self.tick_work_max_s = work
        if not self.sim_time:
            if caught_up:
                self.step_overruns += 1
            if work * 1e9 > self.tick_period_ns:
                self.tick_overruns += 1
        r = self.runner
        if r.policy.timed_out:
            age = r.policy.age(k * r.dt_ns * 1e-9)
            self.get_logger().warn(
                f'no command for {age:.3f} s (> command_timeout_s '
                f'{self.cfg.command_timeout_s:g} s): holding zero wrench',
                throttle_duration_sec=WARN_PERIOD_S)

    def _step_failed(self, exc: Exception) -> None:
        """Count, log (throttled) and reset after a stepper that refused its state."""
        self.tick_errors += 1
        self.error_in_window = True
        self.get_logger().error(f'step failed ({exc}); reset to the initial state',
                                throttle_duration_sec=WARN_PERIOD_S)
        self._reset('error')

    def _note_nonfinite(self) -> None:
        """Log, diagnose and record the runner's non-finite resets since the last tick."""
        r = self.runner
        total = self.nonfinite_before + r.nonfinite_resets
        if total == self.nonfinite_seen:
            return
        self.nonfinite_seen = total
        self.error_in_window = True
        self.get_logger().error(
            f'the state went non-finite; reset to the initial state at '
            f'{r.epoch_t_ns} ns (nothing non-finite was published; {total} so far)',
            throttle_duration_sec=WARN_PERIOD_S)
        if self.writer is not None:
            self.writer.add_metadata(RESET_METADATA_NAME, {
                't_ns': str(r.epoch_t_ns), 'epoch': str(r.epoch), 'reason': 'nonfinite'})

    def _emit(self, k: int, t_ns: int, out, wrench=None) -> None:
        self.emitted_step = k
        if wrench is None:
            wrench = self.runner.current_wrench()
        sub = self.subscribed
        want = sub if self.writer is None else None      # a recording takes every topic
        data = self.encoder.encode(t_ns, out, want)
        pub = self.pub
        for name, b in data.items():
            if sub[name]:
                pub[name].publish(b)
        wall = time.time_ns()
        if self._native_unbooked is not None:      # the C thread's rows before this one
            self._native_book()
        self._published(t_ns, wall)
        if self.writer is not None:
            topic = self.topic
            for name, b in data.items():
                self.writer.write_raw(topic[name], b, t_ns, wall)
        for name, b in self.structural.encode_one(k, t_ns, out.p, out.q, out.nu, out.eta,
                                                  out.eta_dot, wrench,
                                                  want):
            p = self.struct_pub.get(name)
            if p is not None and sub.get(name, False):
                p.publish(b)
            if self.writer is not None:
                self.writer.write_raw(self.struct_topic[name], b, t_ns, wall)
        for name, b in (self.exit_topics.encode_one(out.p, out.q) if self.family else ()):
            if sub[name]:
                self.exit_pub[name].publish(b)
            if self.writer is not None:
                self.writer.write_raw(self.exit_topic[name], b, t_ns, wall)
        if self.debug_pub:
            state = State(k, out.p, out.q, out.nu, out.eta, out.eta_dot)
            terms = self.stepper.load_terms(state, wrench)
            for term, w in terms.items():
                self.debug_pub[term].publish(self.debug_encoder.encode(t_ns, w))

    # ------------------------------------------------------------ commands, services
    def _on_command(self, raw: bytes) -> None:
        """Put a command into the slot (latest wins) and wake the stepping thread."""
        now = self._now_ns()
        wall = time.time_ns()
        if now is None:
            self.get_logger().warn('command before the first /clock message: dropped',
                                   throttle_duration_sec=WARN_PERIOD_S)
            return
        if self.native is not None and self.native.armed and self._native_command(raw, now,
                                                                                  wall):
            return
        self._put_slot(raw, now, wall)
        self._ring()

    def _put_slot(self, raw: bytes, now: int, wall: int) -> None:
        """
        Put a command received at ``now`` (node clock) into the slot: the latest wins.

        A command it replaces is counted once: as superseded if it was valid, else under the
        reason it would have been rejected for (it would have changed nothing).
        """
        with self._slot_lock:
            old, self._slot = self._slot, (raw, now, wall)
            if old is not None:
                why = self._rejection(old[0])
                if why is None:
                    self.commands_superseded += 1
                else:
                    self.superseded_rejected[why] += 1

    def _rejection(self, raw: bytes) -> str | None:
        """Return why the policy would reject a command ('malformed', ...; None: valid)."""
        got = _decode_command(raw)
        r = self.runner
        if got is None:
            return 'malformed'
        if r is None:
            return None
        status, w = r.policy.classify(*got)
        return status if w is None else None

    def _native_command(self, raw: bytes, now: int, wall: int) -> bool:
        """
        Hand a valid command to the running C thread (the executor thread; False: it cannot).

        The C thread takes it at the first step boundary after its receipt that is after
        the last step it published, as :meth:`_take_command` would, and publishes that
        step at once with ``publish_on_command``. It is checked, counted and recorded here;
        the runner adopts it when the Python thread takes over (:meth:`_native_take`). A
        command the C thread cannot take (a malformed or rejected one, one after the held
        command's timeout, one before it applied the last) goes to the slot.
        """
        fast = decode_wrench(raw)
        if fast is None:
            return False
        frame_id, wrench, _ = fast
        with self._lock:
            g, r = self.native, self.runner
            if g is None or not g.armed or self._slot is not None:
                return False
            status, w = r.policy.classify(frame_id, wrench)
            if w is None:
                return False
            got = g.command(now, w, self.publish_on_command, r.policy.command_timeout_s)
            if got is None:
                return False
            self._native_booked(raw, now, wall, frame_id, w, *got, status)
        return True

    def _take_command(self, raw: bytes, now: int, wall: int, latency: bool = True) -> int | None:
        """
        Validate and schedule a command from the slot (stepping thread, under the lock).

        Returns the step at which it takes effect (None: rejected or malformed). ``latency``:
        count its receipt-to-publish latency (False: already counted).
        """
        got = _decode_command(raw)
        if got is None:
            self.commands_malformed += 1
            self.get_logger().warn('malformed cmd_wrench message dropped; '
                                   f'{self.commands_malformed} so far',
                                   throttle_duration_sec=WARN_PERIOD_S)
            return None
        frame_id, wrench = got
        r = self.runner
        # a step whose output is already published keeps the previous command: this one
        # takes effect at the next boundary (and is recorded so)
        now = r.effect_time(now)
        applied = r.submit(frame_id, wrench, now)
        if self.writer is not None:
            self.writer.write_raw(self.cmd_topic, raw, applied.t_ns, now)
        if applied.wrench is not None and latency:
            self.pending_latency.append((applied.t_ns, wall))
        self._warn_command(applied.status, frame_id)
        return applied.step if applied.wrench is not None else None

    def _warn_command(self, status: str, frame_id: str) -> None:
        st = self.runner.policy.stats
        if status == 'nonfinite':
            self.get_logger().warn('cmd_wrench with NaN/Inf rejected (previous command '
                                   f'held); {st.rejected_nonfinite} so far',
                                   throttle_duration_sec=WARN_PERIOD_S)
        elif status == 'frame':
            self.get_logger().warn(
                f'cmd_wrench in frame {frame_id!r} rejected: expected '
                f'{self.cfg.body_frame!r} or empty; {st.rejected_frame} so far',
                throttle_duration_sec=WARN_PERIOD_S)
        elif status == 'clamped':
            self.get_logger().warn(
                f'cmd_wrench beyond max_force_n {self.cfg.max_force_n:g} N / max_torque_nm '
                f'{self.cfg.max_torque_nm:g} N m clamped; {st.clamped} so far',
                throttle_duration_sec=WARN_PERIOD_S)

    def _reset(self, reason: str) -> int:
        t = self.runner.reset()
        self._take_slot()             # a command not taken yet is pending: dropped too
        self.emitted_step = -1
        self.pending_latency.clear()
        if self.writer is not None:   # a replay does not reproduce requested resets
            self.writer.add_metadata(RESET_METADATA_NAME, {
                't_ns': str(t), 'epoch': str(self.runner.epoch), 'reason': reason})
        return t

    def _on_reset(self, request, response):
        if self.runner is None:
            response.success = False
            response.message = 'not started (no /clock yet)'
            return response
        with self._lock:                  # between two ticks of the stepping thread
            self._native_take()
            t = self._reset('request')
            self.resets += 1
            epoch = self.runner.epoch
        self._ring()                  # the new epoch's first output is due at t
        response.success = True
        response.message = f'reset to the initial state: epoch {epoch} starts at t = {t} ns'
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------ diagnostics
    def _window_start(self) -> dict:
        r = self.runner
        return {'wall': time.monotonic(),
                'step_time_ns': r.t_of(r.state.step) if r is not None else None,
                'epoch': r.epoch if r is not None else 0,
                'rejected': r.policy.stats.rejected if r is not None else 0,
                'refusals': getattr(self, 'parameter_refusals', 0)}

    def _diagnostic_values(self, win: dict, tick_max: float) -> list[tuple[str, str]]:
        r = self.runner
        st = r.policy.stats
        wall = self.window['wall'] - win['wall']
        sim = (self.window['step_time_ns'] - win['step_time_ns']) * 1e-9 \
            if win['step_time_ns'] is not None and win['epoch'] == r.epoch else float('nan')
        rtf = sim / wall if wall > 0 else float('nan')
        t_k = r.t_of(r.state.step)
        age = r.policy.age((r.state.step * r.dt_ns) * 1e-9)
        lat = list(self.latency_s)
        sup = self.superseded_rejected
        return [('real_time_factor', f'{rtf:.4f}'), ('step', str(r.state.step)),
                ('step_time_s', f'{t_k * 1e-9:.6f}'),
                ('reset_epoch', str(r.epoch)), ('epoch_start_ns', str(r.epoch_t_ns)),
                ('steps_total', str(self.steps_total)), ('ticks', str(self.ticks)),
                ('tick_overruns', str(self.tick_overruns)),
                ('step_overruns', str(self.step_overruns)),
                ('deadline_misses', str(self.deadline_misses)),
                ('tick_work_max_ms', f'{tick_max * 1e3:.3f}'),
                ('publishes', str(self.publishes)),
                ('command_age_s', 'none' if age is None else f'{age:.4f}'),
                ('command_timed_out', str(r.policy.timed_out).lower()),
                ('commands_received', str(st.received + self.commands_superseded
                                          + self.commands_malformed + sum(sup.values()))),
                ('commands_superseded', str(self.commands_superseded)),
                ('commands_accepted', str(st.accepted)),
                ('commands_clamped', str(st.clamped)),
                ('commands_rejected_nonfinite', str(st.rejected_nonfinite
                                                    + sup['nonfinite'])),
                ('commands_rejected_frame', str(st.rejected_frame + sup['frame'])),
                ('commands_malformed', str(self.commands_malformed + sup['malformed'])),
                ('command_timeouts', str(st.timeouts)),
                # receipt to publish; 'none' before the first command's effect
                ('latency_p99_ms', f'{np.percentile(lat, 99) * 1e3:.3f}' if lat else 'none'),
                ('latency_samples', str(len(lat))),
                ('latency_max_ms', f'{max(lat) * 1e3:.3f}' if lat else 'none'),
                ('nonfinite_resets', str(self.nonfinite_before + r.nonfinite_resets)),
                ('tick_errors', str(self.tick_errors)),
                ('clock_restarts', str(self.clock_restarts)),
                ('resets', str(self.resets)),
                ('max_force_n', f'{self.cfg.max_force_n:g}'),
                ('max_torque_nm', f'{self.cfg.max_torque_nm:g}'),
                ('peak_tip_deflection_m', f'{r.peak_tip:.6e}'),
                *self._structural_values(),
                ('basis', self.basis.identity), ('basis_file', str(self.cfg.basis_file)),
                ('modes', str(self.stepper.n_modes)),
                ('clock', 'sim' if self.sim_time else 'wall'),
                ('tick', 'clock' if self.sim_time else 'publish'),
                ('publish_on_command', str(self.publish_on_command).lower()),
                ('native_publish', 'on' if self.native else 'off'),
                ('native_publishes', str(self.native_publishes)),
                ('command_intake', 'native' if self.intake else 'executor'),
                *self._intake_values(),
                ('native_publish_errors', str(
                    self.native.status()['errors'] if self.native else 0))]

    def _intake_values(self) -> list[tuple[str, str]]:
        """Report the intake: commands the C thread took itself, messages dropped, errors."""
        if not self.intake or self.native is None:
            return []
        st = self.native.status()
        return [('native_commands', str(st['taken'])),
                ('intake_dropped', str(st['dropped'])),
                ('intake_errors', str(st['intake_errors']))]

    def _structural_values(self) -> list[tuple[str, str]]:
        """Bending stress per load station (last and peak, Pa) and refused parameters."""
        s = self.structural
        out = [('load_stations', ','.join(s.load_names)),
               ('sensor_stations', ','.join(s.sensor_names) or 'none')]
        if s.has_stress:
            for n in s.load_names:
                out.append((f'stress_pa.{n}', f'{s.last_stress.get(n, 0.0):.6e}'))
                out.append((f'peak_stress_pa.{n}', f'{s.peak_stress[n]:.6e}'))
            out.append(('max_stress_pa', f'{max(s.peak_stress.values(), default=0.0):.6e}'))
        else:
            out.append(('max_stress_pa', 'n/a (no section geometry in the basis)'))
        out.append(('parameter_refusals', str(self.parameter_refusals)))
        if self.parameter_refusal:
            out.append(('last_parameter_refusal', self.parameter_refusal))
        return out

    def _publish_diagnostics(self) -> None:
        self._refresh_subscribed()
        with self._lock:      # a consistent snapshot, between two ticks
            native = self.native is not None and self.native.armed
            self._native_take()           # the runner where the C thread got to
            status = self._diagnostic_status()
            if native and self._slot is None:
                # the C thread steps on at once (if nothing else is due): its next publish
                # step does not wait for the stepping thread to wake, which on a loaded
                # machine made late publishes around every snapshot
                self._native_arm(0)
        if self.native is not None:
            self._ring()                  # the stepping thread (or the C thread) steps again
        arr = DiagnosticArray(status=[status])
        now = self.get_clock().now().nanoseconds
        _stamp(arr.header.stamp, now)
        self.diag_pub.publish(arr)
        if self.writer is not None:
            data = serialize_message(arr)
            with self._lock:
                if not self.writer.finished:
                    self.writer.write_raw('/diagnostics', data, now, time.time_ns())

    def _diagnostic_status(self) -> DiagnosticStatus:
        r = self.runner
        win, self.window = self.window, self._window_start()
        tick_max, self.tick_work_max_s = self.tick_work_max_s, 0.0
        status = DiagnosticStatus(name=self.diag_name, hardware_id=self.basis.identity)
        if r is None:
            status.level = DiagnosticStatus.WARN
            status.message = 'waiting for /clock'
            kv = [('clock', 'sim')]     # never an empty array: see serialize_message's bug
        else:
            kv = self._diagnostic_values(win, tick_max)
            problems = []
            level = DiagnosticStatus.OK
            if self.error_in_window:
                self.error_in_window = False
                level = DiagnosticStatus.ERROR
                problems.append('state went non-finite: reset')
            if r.policy.timed_out:
                problems.append('command timed out: zero wrench')
            if self.family:                      # the wetted fraction (io/exit_topics.py)
                exit_kv, exit_problems = self.exit_topics.diagnostic_values(r.state)
                kv += exit_kv
                problems += exit_problems
            elif self.basis.wetted_fraction >= 1.0 and r.state.p[2] > self.cfg.free_surface_z:
                # the free surface is free_surface_z (default 0, doc/design.md §2); this basis
                # is fully submerged
                problems.append('body origin above the free surface: the submerged basis '
                                'no longer applies')
            if self.parameter_refusals != win.get('refusals', self.parameter_refusals):
                problems.append(self.parameter_refusal)
            new_rej = r.policy.stats.rejected - win['rejected']
            if new_rej > 0:
                problems.append(f'{new_rej} commands rejected')
            if level == DiagnosticStatus.OK and problems:
                level = DiagnosticStatus.WARN
            status.level = level
            status.message = '; '.join(problems) if problems else 'running'
        status.values = [KeyValue(key=k, value=v) for k, v in kv]
        return status

    # ------------------------------------------------------------ shutdown
    def finish_recording(self) -> None:
        """Finish the MCAP recording (idempotent)."""
        if self.writer is not None:
            self.writer.finish()

    def destroy_node(self):
        """Stop the stepping thread, finish the recording, then destroy the node."""
        try:
            self.stop_stepping()
            with self._lock:
                self._native_take()            # what it published is recorded too
                if self.native is not None:
                    self.native.close()        # before the publishers go
                    self.native = None
                self._close_intake()
                self.finish_recording()
        finally:
            super().destroy_node()


def _rcl_reason(exc: Exception) -> str:
    """Return rcl's error message on one line, without its source locations."""
    text = ' '.join(str(exc).split())
    return text.split(', at /')[0]


def _parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog='hydroelastic_node', description=__doc__.split('\n')[1])
    p.add_argument('--publish-on-command', choices=('auto', 'on', 'off'), default='auto',
                   help='also publish the output of the step at which a command takes effect '
                   '(auto: on with the wall clock, off with /clock)')
    p.add_argument('--native-publish', choices=('auto', 'off'), default='auto',
                   help='auto (default, where librcl is found): a native thread steps, '
                   'publishes and takes commands between two events (doc/realtime.md); off: '
                   'Python only')
    # the executor's command callback in place of the C thread's own subscription: what
    # the node falls back to by itself; kept for the tests that compare the two
    p.add_argument('--command-intake', choices=('native', 'executor'), default='native',
                   help=argparse.SUPPRESS)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; 2 on a start-up error."""
    argv = sys.argv if argv is None else argv
    try:
        args = _parser().parse_args(remove_ros_args(args=argv)[1:])
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:      # rcl refuses the arguments (a params file it cannot parse)
        print(f'{NODE_NAME}: {_rcl_reason(exc)}', file=sys.stderr)
        return 2
    stop = []
    # SIGINT and SIGTERM end the spin loop below; the recording is finished in `finally`
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    node = None
    code = 0
    try:
        try:
            node = HydroelasticNode(native_publish=args.native_publish,
                                    command_intake=args.command_intake,
                                    publish_on_command=args.publish_on_command)
        except HydroelasticError as exc:
            print(f'{NODE_NAME}: {exc}', file=sys.stderr)
            return 2
        except RuntimeError as exc:   # rcl refuses an entity (a topic name too long)
            print(f'{NODE_NAME}: {_rcl_reason(exc)}', file=sys.stderr)
            return 2
        executor = EventsExecutor()
        executor.add_node(node)
        # the start-up objects (basis, stepper, encoders, the executor's) never need scanning:
        # no collection pause while the node runs
        gc.freeze()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        try:
            # EventsExecutor.spin() and spin_once() without a timeout (rclpy 7.1.6 wheels)
            # neither fire timers nor return on shutdown, and burn a core: spin in slices
            while rclpy.ok() and not stop and node.fatal is None:
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        if node.fatal is not None:
            raise node.fatal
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

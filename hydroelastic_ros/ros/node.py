"""
``hydroelastic_node``: the coupled rigid-elastic stepper behind ROS 2 topics.

    hydroelastic_node [--publish-on-command auto|on|off] [--native-publish auto|off]
                      --ros-args [--params-file node.yaml] [-p name:=value] [-r __ns:=/veh1]

The node wires; :class:`~hydroelastic_ros.core.dynamics.runner.Runner` computes (doc/design.md §5).
Topics (relative, so a namespace works): subscribes ``cmd_wrench`` (geometry_msgs/WrenchStamped,
body frame, at the thrust point); publishes the outputs of :data:`..io.encoding.messages.OUTPUTS`
(``odom``, ``pose``, ``modal_state``, ``tip_deflection``) at ``publish_rate_hz`` (the output of
step k stamped t_k = t0 + k dt), the structural topics of :mod:`..io.encoding.structural_topics`
(``loads/<station>``, ``sensor/<station>``, ``body_markers``, and ``/tf`` when tf2_msgs is
importable) and ``/diagnostics`` at 1 Hz; service ``~/reset`` (std_srvs/Trigger).

What the node holds, each in its own module:

* :mod:`.parameters`: the parameters, declared from :data:`..core.dynamics.config.SPECS` and
  validated through rclpy's public API;
* :mod:`.outputs`: the one output sink that publishes, records and counts every output step,
  as CDR bytes from the fixed-layout encoders of :mod:`..io.encoding.cdr_fast` (the bytes the
  recording and the replay write);
* :mod:`.loop`: the stepping loop, in Python, or :mod:`.native_loop` with a C thread that
  steps and publishes between two events (``--native-publish auto``, the default with the
  wall clock; not with /clock, a basis family or the debug wrenches, nor where the library
  or rcl's entities cannot be had: then the Python loop runs, and says why in one line);
* :mod:`.diagnostics`: the 1 Hz status.

Parameter changes, ``~/reset`` and the diagnostics snapshot land between two steps
(:meth:`~.loop.PythonLoop.paused`). ``~/reset`` starts a new epoch (see
:mod:`..core.dynamics.runner`): its reply, /diagnostics (``reset_epoch``, ``epoch_start_ns``) and
the recording (a ``hydroelastic_ros.reset`` metadata record) give the epoch's start time; every
output stamped at or after it is from the initial state on. A state that goes non-finite, or beyond
the runner's divergence bound, is reset by the runner's policy, the same in a replay.

Start-up errors (unknown or out-of-range parameters, bad basis, existing recording, arguments
rcl refuses) print one line on stderr and exit with status 2.
"""
from __future__ import annotations

import argparse
from dataclasses import replace
import gc
import signal
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger

from .diagnostics import Diagnostics
from .loop import PythonLoop
from .native_loop import COMMAND_QOS_DEPTH, open_native
from .outputs import OutputSink, rcl_reason
from .parameters import (check_changes, declare, message_class, read_config,
                         STATION_PARAMETERS, station_refusal)
from ..core.dynamics.stepper import Stepper
from ..core.dynamics.stepping import configure
from ..core.exit.exit_stepper import ExitStepper
from ..io.command_line import OneLineParser
from ..io.encoding.exit_topics import ExitTopics, is_family, load_model
from ..io.encoding.structural_topics import StructuralTopics
from ..io.errors import HydroelasticError, ParameterError
from ..io.files.params import NODE_NAME
from ..io.files.paths import default_basis_path

__all__ = ['HydroelasticNode', 'main', 'message_class']

DIAG_PERIOD_S = 1.0
SWITCH_INTERVAL_S = 0.0005   # GIL hand-over bound: the stepping thread waits at most this long


class HydroelasticNode(Node):
    """The live node (see the module docstring). Raises HydroelasticError at start-up."""

    def __init__(self, *, publish_on_command: str = 'auto', native_publish: str = 'auto',
                 command_intake: str = 'native', node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, automatically_declare_parameters_from_overrides=True,
                         **kwargs)
        # the configuration, the basis and the stepper (all heavy work happens here)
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
        self.cfg = configure(self.stepper, replace(
            self.stepper.config, thrust_point_x=self.stepper.thrust_x,
            tip_station_x=self.stepper.tip_x))
        try:
            self.structural = StructuralTopics(self.stepper, world=self.cfg.world_frame,
                                               body=self.cfg.body_frame)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.exit_topics = ExitTopics(self.stepper) if self.family else None

        # parameters
        self.parameter_refusals = 0
        self.parameter_refusal = ''
        self.resets = 0
        declare(self, self.cfg)
        self.add_pre_set_parameters_callback(self._before_set_parameters)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        self.publish_on_command = (publish_on_command == 'on'
                                   or (publish_on_command == 'auto' and not self.sim_time))
        self._warn_aliasing()

        # outputs, the recording, and the loop that steps
        self.sink = OutputSink(self, self.stepper, self.cfg, self.structural, self.exit_topics,
                               sim_time=self.sim_time)
        self.native_publish = native_publish
        loop_kw = {'sim_time': self.sim_time, 'publish_on_command': self.publish_on_command}
        self.loop = None
        if native_publish != 'off' and not (self.sim_time or self.family or
                                            self.sink.debug_pub):
            self.loop, why = open_native(self, self.stepper, self.sink,
                                         intake=command_intake == 'native', **loop_kw)
            if self.loop is None:
                self.get_logger().info(f'stepping in Python only: {why}')
            elif not self.loop.intake and command_intake == 'native':
                self.get_logger().info(f'commands taken by the executor: '
                                       f'{self.loop.intake_reason}')
        if self.loop is None:
            self.loop = PythonLoop(self, self.stepper, self.sink, **loop_kw)
        if not self.intake:
            self.create_subscription(WrenchStamped, 'cmd_wrench', self.loop.on_command,
                                     QoSProfile(depth=COMMAND_QOS_DEPTH), raw=True)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                              QoSProfile(depth=10))
        self.diagnostics = Diagnostics(self)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_timer(DIAG_PERIOD_S, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        if self.sim_time:
            self.create_subscription(
                ClockMsg, '/clock', self._on_clock,
                QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        # a full collection takes about 20 ms here: done before the run's clock starts, not
        # while the stepping thread keeps its deadlines (five late publishes at each start);
        # main() freezes what is left (gc.freeze), a process-wide choice that is not the node's
        gc.collect()
        self.loop.start()
        self.get_logger().info(
            f'basis {self.basis.identity} ({self.stepper.n_modes} modes), '
            f'{self.cfg.integration_rate_hz:g} Hz integration, {self.cfg.publish_rate_hz:g} Hz '
            f'publish, publish_on_command={str(self.publish_on_command).lower()}, '
            f'native publishing={"on" if self.native else "off"}, '
            f'command intake={"native" if self.intake else "executor"}, '
            f'clock={"/clock" if self.sim_time else "wall"}'
            + (f', recording {self.cfg.record_path}' if self.sink.writer else ''))

    # ------------------------------------------------------------ what the loop is
    @property
    def runner(self):
        """Return the runner of the current run (None before the first /clock message)."""
        return self.loop.runner

    @property
    def native(self):
        """Return the C thread of the native loop (None: the Python loop)."""
        return getattr(self.loop, 'gen', None)

    @property
    def intake(self) -> bool:
        """Whether the C thread takes cmd_wrench itself."""
        return bool(getattr(self.loop, 'intake', False))

    @property
    def publishes(self) -> int:
        return self.sink.publishes

    @property
    def native_publishes(self) -> int:
        return getattr(self.loop, 'native_publishes', 0)

    @property
    def stepping_thread(self):
        return self.loop.thread

    def stop_stepping(self) -> None:
        """Stop the stepping thread and wait for it (idempotent)."""
        self.loop.stop()

    # ------------------------------------------------------------ parameters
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
            if p.name in STATION_PARAMETERS:
                self.parameter_refusals += 1
                self.parameter_refusal = station_refusal(p, self.structural,
                                                         self.basis.nodes_x)
                self.get_logger().warn(self.parameter_refusal)
        return params

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes, refused = check_changes(params, self.sim_time)
        if refused is not None:
            return SetParametersResult(successful=False, reason=refused)
        if not changes:
            return SetParametersResult(successful=True)
        with self.loop.paused():       # between two steps, never in one
            if 'tip_station_x' in changes:
                try:
                    self.stepper.set_tip_station(changes['tip_station_x'])
                except ValueError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
            self._apply_changes(changes)
        return SetParametersResult(successful=True)

    def _apply_changes(self, changes: dict) -> None:
        """
        Apply run-time changes of the writable parameters (the loop paused).

        They take effect at the next step boundary; ``initial_position`` and
        ``initial_rpy_deg`` at the next reset. A replay of a recording made before them does
        not reproduce them: they are logged.
        """
        self.structural.settle_stress()    # the stress of steps taken under the old values
        cfg = self.cfg = configure(self.stepper, replace(self.cfg, **changes))  # clamps resolved
        if 'deflection_scale' in changes:
            self.structural.set_deflection_scale(cfg.deflection_scale)
        if self.runner is not None:
            self.runner.set_command_limits(max_force_n=cfg.max_force_n,
                                           max_torque_nm=cfg.max_torque_nm,
                                           command_timeout_s=cfg.command_timeout_s)
        self.get_logger().info(f'parameters changed: {changes}')

    # ------------------------------------------------------------ clock, reset, diagnostics
    def _on_clock(self, msg) -> None:
        self.loop.on_clock(int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec))

    def _on_reset(self, request, response):
        if self.runner is None:
            response.success = False
            response.message = 'not started (no /clock yet)'
            return response
        with self.loop.paused():
            t = self.loop.reset('request')
            self.resets += 1
            epoch = self.runner.epoch
        response.success = True         # the new epoch's first output is due at t
        response.message = f'reset to the initial state: epoch {epoch} starts at t = {t} ns'
        self.get_logger().info(response.message)
        return response

    def _diagnostic_status(self):
        """Return the diagnostics status now (the caller holds the loop paused)."""
        return self.diagnostics.status()

    def _publish_diagnostics(self) -> None:
        self.sink.refresh_subscribed()
        # a consistent snapshot, between two steps; the C thread steps on at once (if
        # nothing else is due): its next publish step does not wait for the stepping thread
        # to wake, which on a loaded machine made late publishes around every snapshot
        with self.loop.paused(resume=True):
            status = self._diagnostic_status()
        arr = DiagnosticArray(status=[status])
        now = self.get_clock().now().nanoseconds
        arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(now, 1_000_000_000)
        self.diag_pub.publish(arr)
        if self.sink.writer is not None:
            data = serialize_message(arr)
            with self.loop.lock:
                self.sink.record_diagnostics(data, now)

    # ------------------------------------------------------------ shutdown
    def finish_recording(self) -> None:
        """Finish the MCAP recording (idempotent)."""
        self.sink.finish()

    def destroy_node(self):
        """Stop the stepping, finish the recording, then destroy the node."""
        try:
            self.loop.stop()
            with self.loop.lock:
                self.loop.take()           # what the C thread published is recorded too
                self.loop.close()          # before the publishers go
                self.sink.finish()
        finally:
            super().destroy_node()


def _parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog='hydroelastic_node', description=__doc__.split('\n')[1])
    p.add_argument('--publish-on-command', choices=('auto', 'on', 'off'), default='auto',
                   help='also publish the output of the step at which a command takes effect '
                   '(auto: on with the wall clock, off with /clock)')
    p.add_argument('--native-publish', choices=('auto', 'off'), default='auto',
                   help='auto (default, where the library and rcl are found): a native '
                   'thread steps, publishes and takes commands between two events '
                   '(doc/realtime.md); off: the Python loop')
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
        print(f'{NODE_NAME}: {rcl_reason(exc)}', file=sys.stderr)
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
            print(f'{NODE_NAME}: {rcl_reason(exc)}', file=sys.stderr)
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
            while rclpy.ok() and not stop and node.loop.fatal is None:
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        if node.loop.fatal is not None:
            raise node.loop.fatal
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

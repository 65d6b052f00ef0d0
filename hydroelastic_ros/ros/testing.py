"""
Run ``hydroelastic_node`` as a separate process on an isolated ROS domain, for tests.

A regression suite asserts on a vehicle's structural response in a few lines::

    import numpy as np
    from hydroelastic_ros.ros.testing import running_node

    def test_first_bending_mode_stays_small():
        with running_node({'basis_file': 'my_auv.npz', 'gravity_mps2': 0.0}) as node:
            node.send([0.0, 0.0, 500.0, 0.0, 0.0, 0.0])      # 500 N heave at the thrust point
            node.wait_for_outputs(250, timeout=5.0)          # one second at 250 Hz
            out = node.outputs()                             # numpy arrays
        assert np.max(np.abs(out['tip'][:, 2])) < 1e-3       # nose deflection < 1 mm
        assert np.all(np.isfinite(out['eta']))

:func:`running_node` starts the node (``python -m hydroelastic_ros.ros.node``, or any
``command=``) with the given parameters written to a temporary ``--params-file``, on a
random ``ROS_DOMAIN_ID`` with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (set in this
process's environment too, so that its client sees only this node), waits until the node
publishes, and yields a :class:`NodeHandle`: send commands (:meth:`~NodeHandle.send`,
:meth:`~NodeHandle.play`, :meth:`~NodeHandle.play_mcap`), drive ``/clock``
(:meth:`~NodeHandle.run_sim`), read outputs as numpy arrays (:meth:`~NodeHandle.outputs`),
get/set parameters, call ``~/reset``. On exit the node gets SIGINT and must exit (its exit
code is in ``NodeHandle.returncode``).
"""
from __future__ import annotations

from contextlib import contextmanager
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Iterable, Iterator, Sequence

import numpy as np

from ..io.encoding.messages import OUTPUT_NAMES, OUTPUT_TYPES, stamp_ns

OUTPUTS = OUTPUT_NAMES


def random_domain_id() -> int:
    """Return a random ROS domain id in [1, 100] (valid for Fast DDS on Linux)."""
    return random.SystemRandom().randint(1, 100)


def _yaml_params(params: dict) -> str:
    import json
    lines = ['/**:', '  ros__parameters:']
    for k, v in params.items():
        lines.append(f'    {k}: {json.dumps(list(v) if isinstance(v, tuple) else v)}')
    return '\n'.join(lines) + '\n'


class NodeHandle:
    """A running node and an in-process client on its domain (see the module docstring)."""

    def __init__(self, proc: subprocess.Popen, *, domain_id: int, namespace: str,
                 node_name: str, log_path: Path, topics: Sequence[str] = OUTPUTS,
                 executor: str = 'single'):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile
        from rosgraph_msgs.msg import Clock

        from .node import message_class

        self.proc = proc
        self.domain_id = domain_id
        self.namespace = namespace.rstrip('/') or ''
        self.node_name = f'{self.namespace}/{node_name}'
        self.log_path = log_path
        self.returncode: int | None = None
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)    # notified on every output message
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.client = rclpy.create_node(f'hydroelastic_test_client_{os.getpid()}_{id(self)}',
                                        context=self.context)
        ns = self.namespace
        self.received: dict[str, list] = {k: [] for k in OUTPUTS + ('diagnostics',)}
        self.recv_ns: dict[str, list] = {k: [] for k in self.received}
        self.diag_stamp_ns: list[int] = []
        self.epoch_start_ns: int | None = None     # of the last reset() (node clock)
        qos = QoSProfile(depth=1000)
        for name in topics:
            self.client.create_subscription(message_class(OUTPUT_TYPES[name]), f'{ns}/{name}',
                                            self._collector(name), qos)
        self.client.create_subscription(DiagnosticArray, '/diagnostics',
                                        self._diag_collector(), qos)
        self.cmd_pub = self.client.create_publisher(WrenchStamped, f'{ns}/cmd_wrench', qos)
        self.clock_pub = self.client.create_publisher(Clock, '/clock', QoSProfile(depth=10))
        self._Wrench, self._Clock = WrenchStamped, Clock
        if executor == 'events':
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=self.context)
        else:
            self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.client)
        self._spin = threading.Thread(target=self._spin_loop, daemon=True)
        self._spin.start()

    # ---------------------------------------------------------------- plumbing
    def _spin_loop(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - context shut down under us
                break

    def _collector(self, name):
        def cb(msg):
            t = time.monotonic_ns()
            with self._lock:
                self.received[name].append(msg)
                self.recv_ns[name].append(t)
                self._arrived.notify_all()
        return cb

    def _diag_collector(self):
        def cb(msg):
            mine = [s for s in msg.status if s.name.startswith(self.node_name + ':')]
            if mine:
                with self._lock:
                    self.received['diagnostics'].append(mine[0])
                    self.recv_ns['diagnostics'].append(time.monotonic_ns())
                    self.diag_stamp_ns.append(stamp_ns(msg))
        return cb

    def log(self) -> str:
        """Return the node's stdout/stderr so far."""
        try:
            return self.log_path.read_text(errors='replace')
        except OSError:
            return ''

    def wait_for(self, pred, timeout: float = 10.0, what: str = 'a condition'):
        """Poll ``pred()`` until it returns something true, and return that (TimeoutError)."""
        return self._wait(pred, timeout, what)

    def _wait(self, pred, timeout: float, what: str):
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            v = pred()
            if v:
                return v
            if self.proc.poll() is not None:
                raise RuntimeError(f'node exited ({self.proc.returncode}) while waiting for '
                                   f'{what}:\n{self.log()[-2000:]}')
            time.sleep(0.005)
        raise TimeoutError(f'timed out after {timeout} s waiting for {what}')

    # ---------------------------------------------------------------- outputs
    def count(self, topic: str = 'modal_state') -> int:
        with self._lock:
            return len(self.received[topic])

    def wait_for_outputs(self, n: int = 1, *, topic: str = 'modal_state',
                         timeout: float = 10.0) -> None:
        """Wait until ``n`` more messages arrived on ``topic`` than now."""
        start = self.count(topic)
        self._wait(lambda: self.count(topic) >= start + n, timeout, f'{n} {topic} messages')

    def messages_since(self, t_ns: int, topic: str = 'modal_state') -> list:
        """Return the messages of ``topic`` stamped at or after ``t_ns`` (node clock)."""
        with self._lock:
            return [m for m in self.received[topic] if stamp_ns(m) >= t_ns]

    def wait_for_stamp(self, t_ns: int, n: int = 1, *, topic: str = 'modal_state',
                       timeout: float = 10.0) -> list:
        """
        Wait until ``n`` messages of ``topic`` stamped at or after ``t_ns`` arrived.

        Returns those that did.
        """
        return self._wait(lambda: (lambda m: m if len(m) >= n else None)(
            self.messages_since(t_ns, topic)), timeout, f'{n} {topic} stamped >= {t_ns} ns')

    def clear(self) -> None:
        with self._lock:
            for k in self.received:
                self.received[k].clear()
                self.recv_ns[k].clear()
            self.diag_stamp_ns.clear()

    def wait_beyond(self, topic: str, n: int, timeout: float) -> int:
        """
        Wait until more than ``n`` messages of ``topic`` arrived, or ``timeout`` s passed.

        Returns the count. Woken by the subscription callback, not by polling: a waiting
        caller takes no GIL time from the client's executor thread (the latency bench).
        """
        t_end = time.monotonic() + timeout
        with self._arrived:
            while len(self.received[topic]) <= n:
                left = t_end - time.monotonic()
                if left <= 0:
                    break
                self._arrived.wait(left)
            return len(self.received[topic])

    def message_range(self, topic: str, start: int) -> tuple[list, list]:
        """Return the messages of ``topic`` from index ``start`` on, and their receipt times."""
        with self._lock:
            return self.received[topic][start:], self.recv_ns[topic][start:]

    def messages(self, topic: str) -> list:
        with self._lock:
            return list(self.received[topic])

    def outputs(self) -> dict[str, np.ndarray]:
        """
        Return the collected outputs as arrays.

        ``t_ns`` (header stamps), ``t`` (s from the first), ``eta``, ``eta_dot``,
        ``generalized_force`` (modal_state), ``tip`` (tip_deflection), ``position``,
        ``orientation`` [x, y, z, w], ``twist`` (odom); ``recv_ns`` (monotonic receipt times
        of modal_state).
        """
        from ..io.encoding.messages import output_arrays
        with self._lock:
            dec = {k: list(v) for k, v in self.received.items()}
            recv = np.array(self.recv_ns['modal_state'], dtype=np.int64)
        res = output_arrays(dec)
        res['recv_ns'] = recv
        if 't_ns' not in res and dec['modal_state']:
            st = [m.header.stamp for m in dec['modal_state']]
            res['t_ns'] = np.array([s.sec * 1_000_000_000 + s.nanosec for s in st], np.int64)
        return res

    def diagnostics(self, timeout: float = 10.0) -> dict:
        """
        Wait for the next diagnostic status of this node and return it.

        As ``{'level': int, 'message': str, 'stamp_ns': int, key: value}``: the key-value
        pairs as strings, ``stamp_ns`` the header stamp of its DiagnosticArray (node clock).
        """
        n = self.count('diagnostics')
        self._wait(lambda: self.count('diagnostics') > n, timeout, 'diagnostics')
        with self._lock:
            s = self.received['diagnostics'][-1]
            t = self.diag_stamp_ns[-1]
        d = {kv.key: kv.value for kv in s.values}
        d['level'] = int.from_bytes(s.level, 'little') if isinstance(s.level, bytes) \
            else int(s.level)
        d['message'] = s.message
        d['stamp_ns'] = t
        return d

    def diagnostics_until(self, pred, timeout: float = 10.0) -> dict:
        """Wait for the first new diagnostic status (1 Hz) for which ``pred(status)`` holds."""
        deadline = time.monotonic() + timeout
        while True:
            d = self.diagnostics(timeout=max(deadline - time.monotonic(), 0.0) + 2.0)
            if pred(d):
                return d
            if time.monotonic() > deadline:
                raise TimeoutError(f'no diagnostics satisfying the condition within {timeout} s '
                                   f'(last: {d.get("message")})')

    def wait_processed(self, n_received: int, timeout: float = 10.0) -> dict:
        """
        Wait until the node has taken ``n_received`` commands in all (its diagnostics say so).

        Returns that diagnostic status. Every output stamped later than its ``stamp_ns`` plus
        one integration step reflects those commands.
        """
        return self.diagnostics_until(lambda d: int(d.get('commands_received', -1))
                                      >= n_received, timeout)

    # ---------------------------------------------------------------- inputs
    def wrench_msg(self, wrench: Sequence[float], frame_id: str = 'base_link', stamp_ns=None):
        m = self._Wrench()
        m.header.frame_id = frame_id
        if stamp_ns is not None:
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        f, t = m.wrench.force, m.wrench.torque
        f.x, f.y, f.z, t.x, t.y, t.z = (float(v) for v in wrench)
        return m

    def send(self, wrench: Sequence[float], frame_id: str = 'base_link') -> int:
        """Publish one command now; returns the monotonic send time (ns)."""
        m = self.wrench_msg(wrench, frame_id)
        t = time.monotonic_ns()
        self.cmd_pub.publish(m)
        return t

    def wait_for_subscriber(self, timeout: float = 10.0) -> None:
        self._wait(lambda: self.cmd_pub.get_subscription_count() > 0, timeout,
                   'the node to subscribe to cmd_wrench')

    def play(self, commands: Iterable[tuple[float, Sequence[float]]],
             frame_id: str = 'base_link') -> None:
        """Send (t_s, wrench) commands at their times from now (wall clock)."""
        t0 = time.monotonic()
        for t, w in commands:
            delay = t0 + t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            self.send(w, frame_id)

    def play_mcap(self, path, topic: str = 'cmd_wrench') -> int:
        """Publish the commands of an MCAP at their log-time spacing; returns the count."""
        from ..io.recording.mcap_io import list_topics, read_messages
        names = [t for t in list_topics(path) if t.strip('/').endswith(topic.strip('/'))]
        if not names:
            raise ValueError(f'{path}: no topic {topic}')
        t0_log = t0 = None
        n = 0
        for rec in read_messages(path, topics=[names[0]]):
            if t0_log is None:
                t0_log, t0 = rec.log_time_ns, time.monotonic_ns()
            delay = (t0 + rec.log_time_ns - t0_log - time.monotonic_ns()) * 1e-9
            if delay > 0:
                time.sleep(delay)
            self.cmd_pub.publish(bytes(rec.data))
            n += 1
        return n

    def publish_clock(self, t_ns: int) -> None:
        c = self._Clock()
        c.clock.sec, c.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        self.clock_pub.publish(c)

    def run_sim(self, duration_s: float, commands: Sequence[tuple[float, Sequence[float]]] = (),
                *, t0_ns: int = 1_000_000_000, speed: float = 10.0,
                clock_period_s: float = 0.01, frame_id: str = 'base_link') -> None:
        """
        Drive ``/clock`` from ``t0_ns`` for ``duration_s`` of sim time at ``speed`` × real time.

        The clock advances in ``clock_period_s`` sim-time increments; each (t_s, wrench)
        command is sent right after the first clock message at or past t0 + t_s (as
        ``ros2 bag play --clock`` interleaves them).
        """
        cmds = sorted(commands, key=lambda c: c[0])
        # the node starts its clock at the first /clock it receives: make sure it hears the
        # first one (and the commands) before driving time
        deadline = time.monotonic() + 10.0
        while (self.clock_pub.get_subscription_count() == 0
               or (cmds and self.cmd_pub.get_subscription_count() == 0)):
            if time.monotonic() > deadline:
                raise TimeoutError('the node did not subscribe to /clock and cmd_wrench')
            time.sleep(0.01)
        # and hold the clock at t0 until the node has started there, so that a slow start
        # does not move its time origin: its first output is stamped t0 (a message that may
        # go out before this client's subscription has matched, and is then lost), or its
        # diagnostics (1 Hz, each repeated) name an epoch starting at t0
        start_key = ('epoch_start_ns', str(int(t0_ns)))

        def started():
            with self._lock:
                return any(stamp_ns(m) == t0_ns for m in self.received['modal_state']) or \
                    any(start_key in ((kv.key, kv.value) for kv in d.values)
                        for d in self.received['diagnostics'])
        deadline = time.monotonic() + 60.0        # a safety net: it ends with the effect
        while not started():
            if time.monotonic() > deadline:
                raise TimeoutError(f'the node did not start at the first /clock ({t0_ns} ns)')
            self.publish_clock(t0_ns)
            time.sleep(0.02)
        i = 0
        n = int(round(duration_s / clock_period_s))
        wall0 = time.monotonic()
        for j in range(n + 1):
            t_sim = j * clock_period_s
            delay = wall0 + t_sim / speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            self.publish_clock(t0_ns + int(round(t_sim * 1e9)))
            while i < len(cmds) and cmds[i][0] <= t_sim + 1e-12:
                self.cmd_pub.publish(self.wrench_msg(cmds[i][1], frame_id))
                i += 1

    # ---------------------------------------------------------------- parameters, services
    def _param_client(self, srv_type, name):
        cli = self.client.create_client(srv_type, f'{self.node_name}/{name}')
        if not cli.wait_for_service(timeout_sec=10.0):
            raise TimeoutError(f'service {self.node_name}/{name} not available')
        return cli

    def _call(self, cli, req, timeout=10.0):
        fut = cli.call_async(req)
        self._wait(fut.done, timeout, f'a reply from {cli.srv_name}')
        return fut.result()

    def get_parameters(self, names: Sequence[str]) -> dict:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        cli = self._param_client(GetParameters, 'get_parameters')
        res = self._call(cli, GetParameters.Request(names=list(names)))
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}

    def set_parameters(self, values: dict) -> list:
        """Set parameters; returns the SetParametersResult list (successful, reason)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        cli = self._param_client(SetParameters, 'set_parameters')
        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                for k, v in values.items()])
        return list(self._call(cli, req).results)

    def reset(self):
        """
        Call ``~/reset``; returns the Trigger response.

        :attr:`epoch_start_ns` is then the start of the new epoch: every output stamped at or
        after it comes from the initial state on (:meth:`wait_for_stamp` waits for those).
        """
        from std_srvs.srv import Trigger
        cli = self._param_client(Trigger, 'reset')
        res = self._call(cli, Trigger.Request())
        if res.success:
            self.epoch_start_ns = int(res.message.rsplit('t = ', 1)[1].split()[0])
        return res

    # ---------------------------------------------------------------- shutdown
    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal the node and wait for it to exit; returns its exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.returncode = self.proc.returncode
        return self.returncode

    def close(self) -> None:
        self.stop()
        try:
            self.executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001
            pass
        self.client.destroy_node()
        import rclpy
        rclpy.try_shutdown(context=self.context)
        self._spin.join(timeout=2.0)


@contextmanager
def running_node(parameters: dict | None = None, *, namespace: str = '',
                 node_name: str = 'hydroelastic_node', domain_id: int | None = None,
                 use_sim_time: bool = False, node_args: Sequence[str] = (),
                 command: Sequence[str] | None = None, env: dict | None = None,
                 startup_timeout: float = 30.0, wait_ready: bool = True,
                 topics: Sequence[str] = OUTPUTS,
                 executor: str = 'single') -> Iterator[NodeHandle]:
    """
    Start the node in a separate process and yield a :class:`NodeHandle`.

    Parameters
    ----------
    parameters : dict, optional
        ROS parameters of the node (``config/node.yaml`` lists them).
    namespace : str
        E.g. ``'/veh1'`` (``-r __ns:=``).
    node_name : str
        The node's name (``-r __node:=`` when not the default).
    domain_id : int, optional
        ROS domain (default: random in [1, 100]); two nodes side by side share one.
    use_sim_time : bool
        The node steps on ``/clock`` (drive it with :meth:`NodeHandle.run_sim`); readiness
        is then the node's parameter service, not its first output.
    node_args : sequence of str
        Extra arguments before ``--ros-args`` (``--native-publish off``,
        ``--publish-on-command off``).
    command : sequence of str, optional
        The executable (default ``python -m hydroelastic_ros.ros.node``).
    env : dict, optional
        Extra environment variables of the node process.
    startup_timeout : float
        Seconds to wait for the node to be ready.
    wait_ready : bool
        Wait for the first output (or the parameter service) and the command subscription.
    topics : sequence of str
        Output topics to collect (fewer = less load on this process); readiness waits for
        ``modal_state``, so keep it.
    executor : str
        The client's executor: ``'single'`` (SingleThreadedExecutor) or ``'events'``
        (rclpy's EventsExecutor, the node's default; the latency bench's client).

    """
    domain_id = random_domain_id() if domain_id is None else int(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    tmp = tempfile.TemporaryDirectory(prefix='hydroelastic_node_')
    params = dict(parameters or {})
    if use_sim_time:
        params['use_sim_time'] = True
    pfile = Path(tmp.name) / 'params.yaml'
    pfile.write_text(_yaml_params(params))
    log_path = Path(tmp.name) / 'node.log'
    cmd = list(command) if command else [sys.executable, '-m', 'hydroelastic_ros.ros.node']
    cmd += list(node_args) + ['--ros-args', '--params-file', str(pfile)]
    if namespace:
        cmd += ['-r', f'__ns:={namespace}']
    if node_name != 'hydroelastic_node':
        cmd += ['-r', f'__node:={node_name}']
    penv = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED='1',
                RCUTILS_COLORIZED_OUTPUT='0', **(env or {}))
    logf = open(log_path, 'wb')
    proc = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT, env=penv)
    handle = None
    try:
        handle = NodeHandle(proc, domain_id=domain_id, namespace=namespace,
                            node_name=node_name, log_path=log_path, topics=topics,
                            executor=executor)
        if wait_ready:
            if use_sim_time:
                handle._param_client(__import__('rcl_interfaces.srv', fromlist=['x'])
                                     .GetParameters, 'get_parameters')
            else:
                handle.wait_for_outputs(1, timeout=startup_timeout)
            handle.wait_for_subscriber(timeout=startup_timeout)
        yield handle
    finally:
        if handle is not None:
            handle.close()
        elif proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
        logf.close()
        tmp.cleanup()


def odom_by_stamp(path) -> dict:
    """Return the odom states of a recording by stamp: p, q, linear and angular velocity."""
    from ..io.recording.mcap_io import read_messages
    res = {}
    for rec in read_messages(path):
        if rec.topic.endswith('/odom'):
            m = rec.decode()
            t = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            p, q = m.pose.pose.position, m.pose.pose.orientation
            v, w = m.twist.twist.linear, m.twist.twist.angular
            res[t] = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z])
    return res

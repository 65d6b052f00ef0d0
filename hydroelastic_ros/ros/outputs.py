"""
The node's one output sink: every output step is published, recorded and counted here.

Both loops (:mod:`.loop`) hand their output steps to :class:`OutputSink`: the Python loop
one step at a time (:meth:`OutputSink.emit`), the native loop the rows its C thread already
published (:meth:`OutputSink.book_row`, which publishes what the C thread does not: the
station topics and the markers). Either way the recording gets every topic with the same
encoders (so the same bytes as the replay), the statistics count the publish, its lateness
and the latency of the commands it shows, and with ``debug_wrenches`` each load term is
published. It also owns the publishers and which of them have a subscriber (their matched
events): without a recording, a topic nobody takes is neither encoded nor published.
"""
from __future__ import annotations

from collections import deque
import time

from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.event_handler import PublisherEventCallbacks, UnsupportedEventTypeError
from rclpy.qos import QoSProfile

from .parameters import message_class
from ..core.dynamics.state import row_layout, State
from ..core.loads.vehicle_loads import TERMS as LOAD_TERMS
from ..io.encoding.cdr_fast import output_encoder, WrenchEncoder
from ..io.encoding.messages import COMMAND_TYPE, OUTPUTS
from ..io.encoding.structural_msgs import MARKER_TOPIC, TF_TOPIC
from ..io.errors import ParameterError
from ..io.recording.mcap_io import McapWriter
from ..io.recording.metadata import METADATA_NAME, RESET_METADATA_NAME

__all__ = ['OutputSink', 'rcl_reason']

LATENCY_KEPT = 1000          # commands in the latency statistics
PENDING_KEPT = 10_000        # commands waiting for their first published effect
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'


def rcl_reason(exc: Exception) -> str:
    """Return rcl's error message on one line, without its source locations."""
    text = ' '.join(str(exc).split())
    return text.split(', at /')[0]


class OutputSink:
    """
    The publishers, the recording and the output statistics of one node.

    ``node``: the rclpy node that owns the publishers; ``stepper``, ``structural``
    (:class:`~..io.encoding.structural_topics.StructuralTopics`) and ``exit_topics`` (a basis
    family's
    :class:`~..io.encoding.exit_topics.ExitTopics`, or None) encode the outputs.
    """

    def __init__(self, node, stepper, cfg, structural, exit_topics, *, sim_time: bool):
        self.node = node
        self.stepper = stepper
        self.structural = structural
        self.exit_topics = exit_topics
        self.sim_time = sim_time
        self.dt_publish_ns = cfg.steps_per_publish * int(round(1e9 / cfg.integration_rate_hz))
        qos = QoSProfile(depth=10)
        self.subscribed: dict[str, bool] = {}
        self.outlets: dict = {}                   # topic -> Publisher, matched-event driven
        self._always_subscribed: set[str] = set()
        self.encoder = output_encoder(stepper.mode_names, world=cfg.world_frame,
                                      body=cfg.body_frame)
        self.pub = {o.name: self._publisher(message_class(o.msg_type), o.name, qos)
                    for o in OUTPUTS}
        # one WrenchStamped per load term, for tuning (off by default: not in the hot path)
        self.debug_pub = ({term: node.create_publisher(WrenchStamped, f'~/debug/{term}', qos)
                           for term in LOAD_TERMS} if cfg.debug_wrenches else {})
        self.debug_encoder = WrenchEncoder(cfg.body_frame)
        self.topic = {o.name: node.resolve_topic_name(o.name) for o in OUTPUTS}
        self.struct_topic = {}
        for name, _ in structural.topics():
            try:
                self.struct_topic[name] = node.resolve_topic_name(name)
            except RuntimeError as exc:      # rcl: too long, or not a valid name
                raise ParameterError(f'station topic {name[:60]!r}'
                                     f'{"..." if len(name) > 60 else ""} (from '
                                     f'load_station_names/sensor_station_names): '
                                     f'{rcl_reason(exc)}') from None
        exit_names = exit_topics.topics() if exit_topics is not None else ()
        self.exit_topic = {name: node.resolve_topic_name(name) for name, _ in exit_names}
        self.exit_pub = {name: self._publisher(message_class(typ), name, qos)
                         for name, typ in exit_names}
        self.cmd_topic = node.resolve_topic_name('cmd_wrench')
        self.writer: McapWriter | None = None
        if cfg.record_path:
            self.writer = McapWriter(cfg.record_path)   # RecordingError if it exists
            self.writer.add_topic(self.cmd_topic, COMMAND_TYPE)
            for o in OUTPUTS:
                self.writer.add_topic(self.topic[o.name], o.msg_type)
            for name, typ in structural.topics():
                self.writer.add_topic(self.struct_topic[name], typ)
            for name, typ in exit_names:
                self.writer.add_topic(self.exit_topic[name], typ)
            self.writer.add_topic('/diagnostics', DIAGNOSTICS_TYPE)
        # the structural topics (io/encoding/structural_topics.py); /tf needs tf2_msgs to publish
        tf_class = None
        try:
            tf_class = message_class('tf2_msgs/msg/TFMessage')
        except (ImportError, AttributeError):
            node.get_logger().warn('tf2_msgs is not importable: not publishing /tf (it is '
                                   'still recorded, with the schema this package ships)')
        self.struct_pub = {}
        for name, typ in structural.topics():
            if typ == 'tf2_msgs/msg/TFMessage':
                if tf_class is not None:
                    self.struct_pub[name] = self._publisher(tf_class, name, qos)
            else:
                self.struct_pub[name] = self._publisher(message_class(typ), name, qos)
        # the statistics of the published output steps
        self.emitted_step = -1
        self.publishes = 0
        self.deadline_misses = 0     # publish step k emitted after t_k + publish period
        self.latency_s: deque = deque(maxlen=LATENCY_KEPT)
        self.pending_latency: deque = deque(maxlen=PENDING_KEPT)   # (t_effect_ns, wall_ns)
        self.before_count = None     # called after a step's publishing, before its counting

    # ------------------------------------------------------------ publishers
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
            pub = self.node.create_publisher(msg_class, name, qos, event_callbacks=(
                PublisherEventCallbacks(matched=matched)))
            self.subscribed[name] = pub.get_subscription_count() > 0
        except UnsupportedEventTypeError:
            pub = self.node.create_publisher(msg_class, name, qos)
            self.subscribed[name] = True
            self._always_subscribed.add(name)
        self.outlets[name] = pub
        return pub

    def refresh_subscribed(self) -> None:
        """Re-read the subscriber counts (a matched event missed is corrected here)."""
        for name, pub in self.outlets.items():
            if name not in self._always_subscribed:
                self.subscribed[name] = pub.get_subscription_count() > 0

    @property
    def native_topics(self) -> dict:
        """Return the publishers a native loop may publish on: the outputs and /tf."""
        names = list(self.encoder.topics) + ([TF_TOPIC] if TF_TOPIC in self.struct_pub else [])
        return {n: self.outlets[n] for n in names}

    @property
    def booked_topics(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """Return the station topics and the markers (published from a native loop's rows)."""
        return (tuple(self.structural.station_topics),
                (MARKER_TOPIC,) if MARKER_TOPIC in self.struct_pub else ())

    # ------------------------------------------------------------ output steps
    def emit(self, k: int, t_ns: int, out, wrench) -> None:
        """Publish, record and count output step ``k`` (stamp ``t_ns``) computed in Python."""
        self.emitted_step = k
        sub = self.subscribed
        writer = self.writer
        want = sub if writer is None else None      # a recording takes every topic
        data = self.encoder.encode(t_ns, out, want)
        pub = self.pub
        for name, b in data.items():
            if sub[name]:
                pub[name].publish(b)
        wall = time.time_ns()
        if self.before_count is not None:      # the native loop's rows before this one
            self.before_count()
        self.published(t_ns, wall)
        if writer is not None:
            topic = self.topic
            for name, b in data.items():
                writer.write_raw(topic[name], b, t_ns, wall)
        for name, b in self.structural.encode_one(k, t_ns, out.p, out.q, out.nu, out.eta,
                                                  out.eta_dot, wrench, want):
            p = self.struct_pub.get(name)
            if p is not None and sub.get(name, False):
                p.publish(b)
            if writer is not None:
                writer.write_raw(self.struct_topic[name], b, t_ns, wall)
        if self.exit_topics is not None:
            for name, b in self.exit_topics.encode_one(out.p, out.q):
                if sub[name]:
                    self.exit_pub[name].publish(b)
                if writer is not None:
                    writer.write_raw(self.exit_topic[name], b, t_ns, wall)
        if self.debug_pub:
            state = State(k, out.p, out.q, out.nu, out.eta, out.eta_dot)
            for term, w in self.stepper.load_terms(state, wrench).items():
                self.debug_pub[term].publish(self.debug_encoder.encode(t_ns, w))

    def book_row(self, step: int, t_ns: int, wall: int, row: np.ndarray, wrench) -> None:
        """
        Book one output step a native loop published at ``wall``; ``row`` its flat outputs.

        As :meth:`emit` after its publishing: the statistics, the stress of a station step,
        the station topics and the markers that are taken (published now, a moment after the
        step), and with a recording every topic (the same encoders, so the same bytes).
        """
        self.published(t_ns, wall)
        self.emitted_step = max(self.emitted_step, step)
        writer = self.writer
        o = self.structural.outputs
        if writer is None and not o.is_structural_step(step) and not (
                o.is_marker_step(step) and self.subscribed.get(MARKER_TOPIC, False)):
            return
        out = row_layout(self.stepper.n_modes).outputs(row)
        if writer is not None:
            for name, b in self.encoder.encode(t_ns, out).items():
                writer.write_raw(self.topic[name], b, t_ns, wall)
        sub = self.subscribed
        for name, b in self.structural.encode_one(
                step, t_ns, out.p, out.q, out.nu, out.eta, out.eta_dot, wrench,
                None if writer is not None else sub):
            if name != TF_TOPIC and sub.get(name, False):  # a station topic, the markers
                self.struct_pub[name].publish(b)
            if writer is not None:
                writer.write_raw(self.struct_topic[name], b, t_ns, wall)

    def published(self, t_ns: int, wall: int) -> None:
        """Count one published output step: deadline, latency of the commands it shows."""
        self.publishes += 1
        if not self.sim_time and wall > t_ns + self.dt_publish_ns:
            self.deadline_misses += 1
        pend = self.pending_latency
        while pend and pend[0][0] <= t_ns:
            self.latency_s.append((wall - pend.popleft()[1]) * 1e-9)

    def new_epoch(self) -> None:
        """Forget the epoch's output steps and the commands waiting for their effect."""
        self.emitted_step = -1
        self.pending_latency.clear()

    # ------------------------------------------------------------ the recording
    def record_command(self, raw: bytes, log_ns: int, publish_ns: int) -> None:
        """Record a command with log time = its effect's step time, publish time = receipt."""
        if self.writer is not None:
            self.writer.write_raw(self.cmd_topic, raw, log_ns, publish_ns)

    def record_start(self, metadata: dict) -> None:
        if self.writer is not None:
            self.writer.add_metadata(METADATA_NAME, metadata)

    def record_reset(self, t_ns: int, epoch: int, reason: str) -> None:
        if self.writer is not None:
            self.writer.add_metadata(RESET_METADATA_NAME, {
                't_ns': str(t_ns), 'epoch': str(epoch), 'reason': reason})

    def record_diagnostics(self, data: bytes, t_ns: int) -> None:
        if self.writer is not None and not self.writer.finished:
            self.writer.write_raw('/diagnostics', data, t_ns, time.time_ns())

    def flush(self) -> None:
        if self.writer is not None:
            self.writer.flush()

    def finish(self) -> None:
        """Finish the MCAP recording (idempotent)."""
        if self.writer is not None:
            self.writer.finish()

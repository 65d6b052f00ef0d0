"""
The structural topics (doc/design.md §4.2, §5): one family table, fixed-layout CDR encoders.

Beside :data:`.messages.OUTPUTS` (one entry per topic), the structural outputs are families
whose topics follow from the configuration:

=====================  ==================================  =====================================
topic                  type                                content
=====================  ==================================  =====================================
``loads/<station>``    geometry_msgs/msg/WrenchStamped     ``base_link``: force and moment that
                                                           the part aft of the station exerts
                                                           on the part forward of it, about the
                                                           station on the axis
``sensor/<station>``   geometry_msgs/msg/PoseStamped       ``base_link``: the deformed section's
                                                           position and orientation
``body_markers``       visualization_msgs/msg/MarkerArray  ``base_link``: deformed axis
                                                           (LINE_STRIP coloured by |M|), and
                                                           the undeformed outline
``/tf``                tf2_msgs/msg/TFMessage              ``world`` → ``base_link``
=====================  ==================================  =====================================

Each encoder lays its message out once (:class:`.cdr_fast.Layout`); ``encode_many`` fills N
copies. The plain-data forms (``*_message``) are what ``mcap_ros2``'s encoder takes; the
tests compare the bytes. IO layer: numpy only.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .cdr_fast import _Fixed, _rows, _sec_nsec, Layout, stamps
from .messages import header
from ...core.dynamics.state import row_layout

__all__ = ['LOAD_TYPE', 'SENSOR_TYPE', 'MARKER_TYPE', 'TF_TYPE', 'MARKER_TOPIC', 'TF_TOPIC',
           'load_topic', 'sensor_topic', 'PoseEncoder', 'MarkerEncoder', 'TfEncoder',
           'pose_message', 'marker_message', 'tf_message', 'LINE_STRIP']

LOAD_TYPE = 'geometry_msgs/msg/WrenchStamped'
SENSOR_TYPE = 'geometry_msgs/msg/PoseStamped'
MARKER_TYPE = 'visualization_msgs/msg/MarkerArray'
TF_TYPE = 'tf2_msgs/msg/TFMessage'
MARKER_TOPIC = 'body_markers'
TF_TOPIC = '/tf'
LINE_STRIP = 4
AXIS_NS, OUTLINE_NS = 'deformed_axis', 'undeformed_outline'
OUTLINE_RGBA = (0.7, 0.7, 0.7, 0.35)
AXIS_RGBA = (1.0, 1.0, 1.0, 1.0)


def load_topic(name: str) -> str:
    """Relative topic of a load station."""
    return f'loads/{name}'


def sensor_topic(name: str) -> str:
    """Relative topic of a sensor section."""
    return f'sensor/{name}'


class PoseEncoder:
    """geometry_msgs/PoseStamped in one frame: [x, y, z, qx, qy, qz, qw] per message."""

    def __init__(self, frame: str):
        lo = Layout()
        lo.header(str(frame))
        lo.float64('pose', 7)
        self._f = _Fixed(lo)
        self.size = self._f.size

    def encode_many(self, t_ns, poses) -> np.ndarray:
        return self._f.stamped_rows(t_ns, 'pose', poses, 7)


def pose_message(t_ns: int, pose, frame: str) -> dict:
    """Return a geometry_msgs/PoseStamped as plain data."""
    p = [float(v) for v in pose]
    return {'header': header(t_ns, frame),
            'pose': {'position': {'x': p[0], 'y': p[1], 'z': p[2]},
                     'orientation': {'x': p[3], 'y': p[4], 'z': p[5], 'w': p[6]}}}


def _marker_layout(lo: Layout, i: int, frame: str, ns: str, scale: float,
                   rgba: Sequence[float], n_points: int, colored: bool,
                   const_points=None) -> None:
    lo.int32(f'sec{i}')
    lo.uint32(f'nanosec{i}')
    lo.string(frame)
    lo.string(ns)
    lo.const_int32(i)                                # id
    lo.const_int32(LINE_STRIP)                       # type
    lo.const_int32(0)                                # action ADD
    lo.const_float64([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])     # pose
    lo.const_float64([scale, 0.0, 0.0])              # scale: x = line width
    lo.const_float32(list(rgba))                     # color
    lo.const_int32(0)                                # lifetime: 0 = forever
    lo.const_uint32(0)
    lo.const_uint8(0)                                # frame_locked
    lo.const_uint32(n_points)
    if const_points is not None:
        lo.const_float64([float(v) for v in np.asarray(const_points).ravel()])
    elif n_points:
        lo.float64(f'points{i}', 3 * n_points)
    lo.const_uint32(n_points if colored else 0)
    if colored and n_points:
        lo.float32(f'colors{i}', 4 * n_points)
    lo.string('')                                    # texture_resource
    lo.const_int32(0)                                # texture: CompressedImage header
    lo.const_uint32(0)
    lo.string('')
    lo.string('')                                    # format
    lo.const_uint32(0)                               # data
    lo.const_uint32(0)                               # uv_coordinates
    lo.string('')                                    # text
    lo.string('')                                    # mesh_resource
    lo.string('')                                    # mesh_file.filename
    lo.const_uint32(0)                               # mesh_file.data
    lo.const_uint8(0)                                # mesh_use_embedded_materials


class MarkerEncoder:
    """
    visualization_msgs/MarkerArray of the body: the deformed axis and the outline.

    Marker 0 (``deformed_axis``): LINE_STRIP of ``n_points`` points with one colour per
    point; marker 1 (``undeformed_outline``): the fixed outline, one faint colour.
    """

    def __init__(self, frame: str, n_points: int, outline, *, line_width: float):
        self.frame = str(frame)
        self.n_points = int(n_points)
        self.outline = np.asarray(outline, dtype=float)
        self.line_width = float(line_width)
        lo = Layout()
        lo.const_uint32(2)
        _marker_layout(lo, 0, self.frame, AXIS_NS, self.line_width, AXIS_RGBA, self.n_points,
                       True)
        _marker_layout(lo, 1, self.frame, OUTLINE_NS, 0.5 * self.line_width, OUTLINE_RGBA,
                       self.outline.shape[0], False, const_points=self.outline)
        self._f = _Fixed(lo)
        self.size = self._f.size

    def encode_many(self, t_ns, points, colors) -> np.ndarray:
        """(N, L) uint8 of N frames: ``points`` (N, P, 3) float64, ``colors`` (N, P, 4)."""
        sec, nsec = stamps(t_ns)
        n = sec.shape[0]
        raw, s = self._f.empty(n)
        for i in (0, 1):
            s[f'sec{i}'], s[f'nanosec{i}'] = sec, nsec
        p = self.n_points
        s['points0'] = _rows(np.asarray(points, dtype=float).reshape(n, -1), n, 3 * p, 'points')
        s['colors0'] = np.asarray(colors, dtype=np.float32).reshape(n, 4 * p)
        return raw


def _marker_dict(t_ns, frame, i, ns, scale, rgba, points, colors) -> dict:
    f32 = [float(np.float32(c)) for c in rgba]
    return {'header': header(t_ns, frame), 'ns': ns, 'id': i, 'type': LINE_STRIP, 'action': 0,
            'pose': {'position': {'x': 0.0, 'y': 0.0, 'z': 0.0},
                     'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}},
            'scale': {'x': float(scale), 'y': 0.0, 'z': 0.0},
            'color': {'r': f32[0], 'g': f32[1], 'b': f32[2], 'a': f32[3]},
            'lifetime': {'sec': 0, 'nanosec': 0}, 'frame_locked': False,
            'points': [{'x': float(a), 'y': float(b), 'z': float(c)} for a, b, c in points],
            'colors': [{'r': float(c[0]), 'g': float(c[1]), 'b': float(c[2]), 'a': float(c[3])}
                       for c in np.asarray(colors, dtype=np.float32).tolist()],
            'texture_resource': '',
            'texture': {'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': ''},
                        'format': '', 'data': []},
            'uv_coordinates': [], 'text': '', 'mesh_resource': '',
            'mesh_file': {'filename': '', 'data': []}, 'mesh_use_embedded_materials': False}


def marker_message(t_ns: int, enc: MarkerEncoder, points, colors) -> dict:
    """Return the MarkerArray of :class:`MarkerEncoder` as plain data (one frame)."""
    return {'markers': [
        _marker_dict(t_ns, enc.frame, 0, AXIS_NS, enc.line_width, AXIS_RGBA, points, colors),
        _marker_dict(t_ns, enc.frame, 1, OUTLINE_NS, 0.5 * enc.line_width, OUTLINE_RGBA,
                     enc.outline, np.zeros((0, 4)))]}


class TfEncoder:
    """tf2_msgs/TFMessage with one transform ``world`` → ``base_link`` (p, q)."""

    def __init__(self, world: str, body: str):
        self.world, self.body = str(world), str(body)
        lo = Layout()
        lo.const_uint32(1)
        lo.int32('sec')
        lo.uint32('nanosec')
        lo.string(self.world)
        lo.string(self.body)                 # child_frame_id
        lo.float64('transform', 7)           # translation xyz, rotation xyzw
        self._f = _Fixed(lo)
        self.size = self._f.size

    def native_plan(self) -> tuple[str, bytes, int, int, list]:
        """
        Return (topic, template, sec offset, nanosec offset, fields) for the native thread.

        As :meth:`~hydroelastic_ros.io.encoding.cdr_fast.OutputEncoder.native_plan`: the transform
        is the first seven float64 of the flat row, p then q (ros/native_step.py).
        """
        f = self._f.fields
        lay = row_layout(0)        # p then q: the first seven float64 of every row
        return (TF_TOPIC, self._f.template, f['sec'][0], f['nanosec'][0],
                [(f['transform'][0], lay.p.start, lay.q.stop)])

    def encode(self, t_ns: int, p, q) -> bytes:
        """One message (the bytes of a row of :meth:`encode_many`)."""
        sec, nsec = _sec_nsec(t_ns)
        return self._f.pack({'sec': sec, 'nanosec': nsec,
                             'transform': [float(v) for v in p] + [float(v) for v in q]})

    def encode_many(self, t_ns, p, q) -> np.ndarray:
        sec, nsec = stamps(t_ns)
        n = sec.shape[0]
        raw, s = self._f.empty(n)
        s['sec'], s['nanosec'] = sec, nsec
        s['transform'] = np.concatenate([_rows(p, n, 3, 'p'), _rows(q, n, 4, 'q')], axis=1)
        return raw


def tf_message(t_ns: int, p, q, *, world: str, body: str) -> dict:
    """Return a tf2_msgs/TFMessage as plain data."""
    return {'transforms': [{
        'header': header(t_ns, world), 'child_frame_id': body,
        'transform': {'translation': {'x': float(p[0]), 'y': float(p[1]), 'z': float(p[2])},
                      'rotation': {'x': float(q[0]), 'y': float(q[1]), 'z': float(q[2]),
                                   'w': float(q[3])}}}]}

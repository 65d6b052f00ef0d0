"""
The published outputs, as one table, and the command message.

:data:`OUTPUTS` is the one owner of what the node publishes, the replay writes and the tests
read: one :class:`OutputTopic` per topic, with its message type, the frame of its header, its
CDR layout (built by :mod:`.cdr_fast` from :attr:`OutputTopic.layout`), which fields of the
stepper's :class:`~hydroelastic_ros.core.dynamics.state.Outputs` fill which float64 fields of the
message (:attr:`OutputTopic.fields`), the same message as plain data for ``mcap_ros2`` (the
independent encoder the tests compare with) and the arrays a decoded message gives back. A
new topic is one entry here plus the computation of what it carries.

Topics and types (doc/design.md §5)::

    odom            nav_msgs/msg/Odometry             world -> base_link, twist in base_link
    pose            geometry_msgs/msg/PoseStamped     world
    modal_state     sensor_msgs/msg/JointState        one name per mode: eta, eta_dot,
                                                      generalized force
    tip_deflection  geometry_msgs/msg/Vector3Stamped  base_link, metres

IO layer: numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

COMMAND_TYPE = 'geometry_msgs/msg/WrenchStamped'
ZERO36 = [0.0] * 36
_NS = 1_000_000_000


@dataclass(frozen=True)
class Frames:
    """What a message's fixed strings are made of: mode names and the two frame ids."""

    mode_names: tuple[str, ...]
    world: str
    body: str

    def of(self, which: str) -> str:
        """Return the frame id of ``'world'`` or ``'body'``."""
        return self.world if which == 'world' else self.body


@dataclass(frozen=True)
class OutputTopic:
    """
    One published output.

    ``layout(lo, frames)`` lays the message out on a :class:`.cdr_fast.Layout` after its
    header (stamp and ``frame_id``, written by the encoder), naming its variable float64
    fields; ``fields`` maps each of those names to the :class:`Outputs` attributes whose
    values fill it, concatenated; ``message(t_ns, out, frames)`` is the same message as
    plain data; ``arrays(msgs)`` turns decoded messages back into named arrays.
    """

    name: str
    msg_type: str
    frame: str                                           # 'world' or 'body'
    layout: Callable[[Any, Frames], None]
    fields: tuple[tuple[str, tuple[str, ...]], ...]
    message: Callable[[int, Any, Frames], dict]
    arrays: Callable[[list], dict]


def stamp(t_ns: int) -> dict:
    """builtin_interfaces/Time of integer nanoseconds, as plain data."""
    return {'sec': int(t_ns // _NS), 'nanosec': int(t_ns % _NS)}


def header(t_ns: int, frame: str) -> dict:
    """std_msgs/Header as plain data."""
    return {'stamp': stamp(t_ns), 'frame_id': frame}


def stamp_ns(msg) -> int:
    """Header stamp of a decoded message, in integer nanoseconds."""
    st = msg.header.stamp
    return int(st.sec) * _NS + int(st.nanosec)


def _vec(a) -> dict:
    return {'x': float(a[0]), 'y': float(a[1]), 'z': float(a[2])}


def _pose(out) -> dict:
    q = out.q
    return {'position': _vec(out.p),
            'orientation': {'x': float(q[0]), 'y': float(q[1]), 'z': float(q[2]),
                            'w': float(q[3])}}


def _xyz(v) -> list:
    return [v.x, v.y, v.z]


# ---------------------------------------------------------------------- the entries
def _odom_layout(lo, fr: Frames) -> None:
    lo.string(fr.body)                  # child_frame_id
    lo.float64('pose', 7)               # position xyz, orientation xyzw
    lo.const_float64(ZERO36)
    lo.float64('twist', 6)              # linear xyz, angular xyz
    lo.const_float64(ZERO36)


def _odom_message(t_ns, out, fr: Frames) -> dict:
    return {'header': header(t_ns, fr.world), 'child_frame_id': fr.body,
            'pose': {'pose': _pose(out), 'covariance': ZERO36},
            'twist': {'twist': {'linear': _vec(out.nu[:3]), 'angular': _vec(out.nu[3:])},
                      'covariance': ZERO36}}


def _odom_arrays(msgs) -> dict:
    return {'position': np.array([_xyz(m.pose.pose.position) for m in msgs]),
            'orientation': np.array([_xyz(m.pose.pose.orientation) + [m.pose.pose.orientation.w]
                                     for m in msgs]),
            'twist': np.array([_xyz(m.twist.twist.linear) + _xyz(m.twist.twist.angular)
                               for m in msgs])}


def _pose_layout(lo, fr: Frames) -> None:
    lo.float64('pose', 7)


def _pose_arrays(msgs) -> dict:
    return {'pose_position': np.array([_xyz(m.pose.position) for m in msgs])}


def _joint_layout(lo, fr: Frames) -> None:
    k = len(fr.mode_names)
    lo.string_sequence(fr.mode_names)
    lo.float64_sequence('position', k)
    lo.float64_sequence('velocity', k)
    lo.float64_sequence('effort', k)


def _joint_message(t_ns, out, fr: Frames) -> dict:
    return {'header': header(t_ns, fr.body), 'name': list(fr.mode_names),
            'position': [float(v) for v in out.eta],
            'velocity': [float(v) for v in out.eta_dot],
            'effort': [float(v) for v in out.generalized_force]}


def _joint_arrays(msgs) -> dict:
    t = np.array([stamp_ns(m) for m in msgs], dtype=np.int64)
    return {'t_ns': t, 't': (t - t[0]) * 1e-9,
            'eta': np.array([list(m.position) for m in msgs]),
            'eta_dot': np.array([list(m.velocity) for m in msgs]),
            'generalized_force': np.array([list(m.effort) for m in msgs])}


def _tip_layout(lo, fr: Frames) -> None:
    lo.float64('vector', 3)


OUTPUTS: tuple[OutputTopic, ...] = (
    OutputTopic('odom', 'nav_msgs/msg/Odometry', 'world', _odom_layout,
                (('pose', ('p', 'q')), ('twist', ('nu',))), _odom_message, _odom_arrays),
    OutputTopic('pose', 'geometry_msgs/msg/PoseStamped', 'world', _pose_layout,
                (('pose', ('p', 'q')),),
                lambda t_ns, out, fr: {'header': header(t_ns, fr.world), 'pose': _pose(out)},
                _pose_arrays),
    OutputTopic('modal_state', 'sensor_msgs/msg/JointState', 'body', _joint_layout,
                (('position', ('eta',)), ('velocity', ('eta_dot',)),
                 ('effort', ('generalized_force',))), _joint_message, _joint_arrays),
    OutputTopic('tip_deflection', 'geometry_msgs/msg/Vector3Stamped', 'body', _tip_layout,
                (('vector', ('tip_deflection',)),),
                lambda t_ns, out, fr: {'header': header(t_ns, fr.body),
                                       'vector': _vec(out.tip_deflection)},
                lambda msgs: {'tip': np.array([_xyz(m.vector) for m in msgs])}),
)
OUTPUT_NAMES = tuple(o.name for o in OUTPUTS)
OUTPUT_TYPES = {o.name: o.msg_type for o in OUTPUTS}


# ---------------------------------------------------------------------- derived forms
def output_messages(t_ns: int, out, mode_names: Sequence[str], *, world: str,
                    body: str) -> dict[str, Any]:
    """{topic: message as plain data} of one stepper output at time ``t_ns``."""
    fr = Frames(tuple(mode_names), world, body)
    return {o.name: o.message(t_ns, out, fr) for o in OUTPUTS}


def output_arrays(decoded_by_topic: dict[str, list]) -> dict[str, np.ndarray]:
    """
    Return named arrays of decoded output messages ({topic: [message, ...]}).

    For comparisons and plots: ``t_ns``, ``t``, ``eta``, ``eta_dot``, ``generalized_force``,
    ``tip``, ``position``, ``orientation`` [x, y, z, w], ``twist``, ``pose_position``.
    """
    res: dict[str, np.ndarray] = {}
    for o in OUTPUTS:
        msgs = decoded_by_topic.get(o.name, [])
        if msgs:
            res.update(o.arrays(msgs))
    return res


def wrench_message(t_ns: int, wrench, frame: str) -> dict:
    """geometry_msgs/WrenchStamped of [Fx, Fy, Fz, Mx, My, Mz] as plain data."""
    w = [float(v) for v in wrench]
    return {'header': header(t_ns, frame),
            'wrench': {'force': {'x': w[0], 'y': w[1], 'z': w[2]},
                       'torque': {'x': w[3], 'y': w[4], 'z': w[5]}}}


def wrench_from_decoded(msg) -> tuple[str, np.ndarray, int]:
    """(frame_id, [Fx, Fy, Fz, Mx, My, Mz], header stamp ns) of a decoded WrenchStamped."""
    f, m = msg.wrench.force, msg.wrench.torque
    return (msg.header.frame_id, np.array([f.x, f.y, f.z, m.x, m.y, m.z], dtype=float),
            stamp_ns(msg))

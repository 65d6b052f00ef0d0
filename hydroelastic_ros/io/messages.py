"""Output messages as plain data (for MCAP) — the one place that maps stepper outputs to the
fields of the ROS messages of DESIGN.md §5. The node fills its rclpy messages from the same
:func:`output_fields` values, so live topics, live recordings and replays agree.

Topics and types::

    odom            nav_msgs/msg/Odometry          world → base_link, twist in base_link
    pose            geometry_msgs/msg/PoseStamped  world
    modal_state     sensor_msgs/msg/JointState     one name per mode: η, η̇, generalized force
    tip_deflection  geometry_msgs/msg/Vector3Stamped  base_link, metres
"""
from __future__ import annotations

from typing import Any

import numpy as np

OUTPUT_TYPES = {
    'odom': 'nav_msgs/msg/Odometry',
    'pose': 'geometry_msgs/msg/PoseStamped',
    'modal_state': 'sensor_msgs/msg/JointState',
    'tip_deflection': 'geometry_msgs/msg/Vector3Stamped',
}
COMMAND_TYPE = 'geometry_msgs/msg/WrenchStamped'
ZERO36 = [0.0] * 36


def stamp(t_ns: int) -> dict:
    return {'sec': int(t_ns // 1_000_000_000), 'nanosec': int(t_ns % 1_000_000_000)}


def header(t_ns: int, frame: str) -> dict:
    return {'stamp': stamp(t_ns), 'frame_id': frame}


def _vec(a) -> dict:
    return {'x': float(a[0]), 'y': float(a[1]), 'z': float(a[2])}


def output_messages(t_ns: int, out, mode_names, *, world: str, body: str) -> dict[str, Any]:
    """{topic: message data} of one stepper output at time t_ns."""
    pose = {'position': _vec(out.p),
            'orientation': {'x': float(out.q[0]), 'y': float(out.q[1]), 'z': float(out.q[2]),
                            'w': float(out.q[3])}}
    return {
        'odom': {'header': header(t_ns, world), 'child_frame_id': body,
                 'pose': {'pose': pose, 'covariance': ZERO36},
                 'twist': {'twist': {'linear': _vec(out.nu[:3]), 'angular': _vec(out.nu[3:])},
                           'covariance': ZERO36}},
        'pose': {'header': header(t_ns, world), 'pose': pose},
        'modal_state': {'header': header(t_ns, body), 'name': list(mode_names),
                        'position': [float(v) for v in out.eta],
                        'velocity': [float(v) for v in out.eta_dot],
                        'effort': [float(v) for v in out.generalized_force]},
        'tip_deflection': {'header': header(t_ns, body), 'vector': _vec(out.tip_deflection)},
    }


def wrench_message(t_ns: int, wrench, frame: str) -> dict:
    w = [float(v) for v in wrench]
    return {'header': header(t_ns, frame),
            'wrench': {'force': {'x': w[0], 'y': w[1], 'z': w[2]},
                       'torque': {'x': w[3], 'y': w[4], 'z': w[5]}}}


def wrench_from_decoded(msg) -> tuple[str, np.ndarray, int]:
    """(frame_id, [Fx, Fy, Fz, Mx, My, Mz], header stamp ns) of a decoded WrenchStamped."""
    f, m = msg.wrench.force, msg.wrench.torque
    st = msg.header.stamp
    return (msg.header.frame_id, np.array([f.x, f.y, f.z, m.x, m.y, m.z], dtype=float),
            int(st.sec) * 1_000_000_000 + int(st.nanosec))


def output_arrays(decoded_by_topic: dict[str, list]) -> dict[str, np.ndarray]:
    """Arrays from decoded output messages (for comparisons and plots)."""
    res: dict[str, np.ndarray] = {}
    ms = decoded_by_topic.get('modal_state', [])
    if ms:
        res['t_ns'] = np.array([int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)
                                for m in ms], dtype=np.int64)
        res['t'] = (res['t_ns'] - res['t_ns'][0]) * 1e-9
        res['eta'] = np.array([list(m.position) for m in ms])
        res['eta_dot'] = np.array([list(m.velocity) for m in ms])
        res['generalized_force'] = np.array([list(m.effort) for m in ms])
    td = decoded_by_topic.get('tip_deflection', [])
    if td:
        res['tip'] = np.array([[m.vector.x, m.vector.y, m.vector.z] for m in td])
    od = decoded_by_topic.get('odom', [])
    if od:
        res['position'] = np.array([[m.pose.pose.position.x, m.pose.pose.position.y,
                                     m.pose.pose.position.z] for m in od])
        res['orientation'] = np.array([[m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                                        m.pose.pose.orientation.z, m.pose.pose.orientation.w]
                                       for m in od])
        res['twist'] = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y,
                                  m.twist.twist.linear.z, m.twist.twist.angular.x,
                                  m.twist.twist.angular.y, m.twist.twist.angular.z] for m in od])
    return res

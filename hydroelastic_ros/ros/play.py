"""
Play a manoeuvre file as ``cmd_wrench`` commands (a separate command process for demos).

    python -m hydroelastic_ros.ros.play config/demo_maneuver.yaml [--topic cmd_wrench]
                                        [--wait-for-subscriber 10]

Publishes geometry_msgs/WrenchStamped at the file's rate on a wall-clock timer, starting when
the node's subscription is seen (so nothing is lost to discovery), and exits at the end.
"""
from __future__ import annotations

import argparse
import sys
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='hydroelastic_play', description=__doc__.split('\n')[0])
    ap.add_argument('maneuver')
    ap.add_argument('--topic', default='cmd_wrench')
    ap.add_argument('--wait-for-subscriber', type=float, default=10.0, metavar='S')
    args, ros_args = ap.parse_known_args(argv)

    from ..io.errors import HydroelasticError
    from ..io.files.maneuver import load_maneuver
    try:
        man = load_maneuver(args.maneuver)
    except HydroelasticError as exc:
        print(f'hydroelastic_play: {exc}', file=sys.stderr)
        return 2
    t_rel, wrenches = man.sample()

    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=ros_args)
    node = rclpy.create_node('hydroelastic_play')
    pub = node.create_publisher(WrenchStamped, args.topic, 10)
    rc = 0
    try:
        deadline = time.monotonic() + args.wait_for_subscriber
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if pub.get_subscription_count() == 0:
            print(f'hydroelastic_play: no subscriber on {pub.topic_name} after '
                  f'{args.wait_for_subscriber:g} s', file=sys.stderr)
            return 1
        start = time.monotonic()
        for t, w in zip(t_rel, wrenches):
            delay = start + t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            msg = WrenchStamped()
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id = man.frame_id
            f, m = msg.wrench.force, msg.wrench.torque
            f.x, f.y, f.z, m.x, m.y, m.z = (float(v) for v in w)
            pub.publish(msg)
        time.sleep(0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    sys.exit(main())

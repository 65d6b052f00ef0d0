"""ROS 2 wiring: the node and the launch-free testing helpers."""

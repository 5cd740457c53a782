"""The nodes' own logic, pure (no rclpy, no I/O): command gate, watchdog and step schedule.

The node modules (piperack.nodes) only translate messages and wire these to rclpy; everything here is
unit-tested without a ROS graph (tests/runtime).
"""

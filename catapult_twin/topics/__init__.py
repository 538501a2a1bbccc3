"""The twin's ROS topics without rclpy: the core's outputs as messages and their CDR bytes.

Imports ``twin``, ``model``, ``plugin_api``, ``log`` (CDR) and the ROS message packages
(std_msgs, diagnostic_msgs, visualization_msgs, nav_msgs, ...: generated classes, no middleware) — never
rclpy, so the ROS node and the MAVLink-only twin publish and log the same bytes.

- ``outlet``: ``TopicOutlet`` (state, transitions, telemetry, markers, launch speed, prediction,
  report) through a ``Publisher``.
- ``diagnostics``: the /diagnostics statuses of the core, and the observers' entries.
- ``markers``: ``~/markers`` as a MarkerArray or its CDR, from ``twin/scene.py``.
- ``telemetry_cdr``: CDR layouts of the telemetry messages, written straight from floats.
- ``vehicle``: the aircraft as nav_msgs/Odometry (site frame) and sensor_msgs/NavSatFix.
- ``frames``: frame ids, joint names, the stamp.
- ``table``: names, types and QoS of the topics and services (ROS-free; the node makes rclpy profiles of them).
"""

"""The MAVLink link (node plug-in): heartbeats, launch messages and commands to and from a ground station.

Imports ``plugin_api``, ``model`` and pymavlink; never rclpy or the node.
"""

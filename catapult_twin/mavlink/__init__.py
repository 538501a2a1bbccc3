"""The MAVLink link (node plug-in): heartbeats, launch messages and commands to and from a ground station.

``link`` is the plug-in (``PARAMETERS``, ``create``) and its observer; ``settings`` its
parameters, ``messages`` what it sends, ``commands`` what it does with what it receives,
``signing``, ``health`` (reconnect, presence, diagnostics) and ``transport`` (non-blocking
UDP/TCP/serial). Imports ``plugin_api``, ``model`` and pymavlink; never rclpy or the node.
"""

"""The MAVLink link (node plug-in): heartbeats, launch messages and commands to and from a ground station.

``link`` is the plug-in (``PARAMETERS``, ``create``) and its observer; ``settings`` its
parameters, ``messages`` what it sends (``streams`` the aircraft's telemetry streams), ``receive`` and ``commands`` what it reads and does
with it, ``signing``, ``health`` (reconnect backoff, presence, the status) and the
non-blocking transports: ``endpoint`` (URL, contract), ``transport`` (UDP out, serial,
opening), ``peers`` (UDP in), ``tcp``. Imports ``plugin_api``, ``model`` and pymavlink;
never rclpy or the node.
"""

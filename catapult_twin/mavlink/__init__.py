"""The MAVLink link (node plug-in): heartbeats, launch messages and commands to and from a ground station.

Imports ``plugin_api``, ``model`` and pymavlink; never rclpy or the node.

- ``link``: the plug-in (``PARAMETERS``, ``create``) and its observer: the twin as the UAV's
  autopilot for a ground station.
- ``settings``: the plug-in's parameters, validated.
- ``messages``: what is sent: heartbeats, VFR_HUD, STATUSTEXT, the launch messages.
- ``streams``: the aircraft's telemetry (GPS, position, home, attitude, health, battery) at PX4's
  default rates, and SET_MESSAGE_INTERVAL's schedule.
- ``commands``: what is received: commands and QGroundControl's set-up requests.
- ``receive``: bounded non-blocking reads, parsing, dispatch.
- ``signing``: MAVLink 2 signing: the key, timestamps, the signature check.
- ``health``: reconnect backoff, the ground station's presence, the ``/diagnostics`` status.
- ``endpoint``: a parsed pymavlink connection string and the non-blocking transport contract.
- ``transport``: UDP out and serial through pymavlink, and opening any URL.
- ``peers``: UDP in: only a sender of a valid frame becomes a peer.
- ``tcp``: TCP client and server transports, non-blocking.
- ``resend``: recorded frames packed afresh and sent to a ground station (``catapult-twin replay --mavlink``).
"""

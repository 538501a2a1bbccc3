"""The twin's ROS-free core: what the aircraft on the catapult is, where and how it moves.

``site`` maps the site's local east-north-up frame (WGS-84) to latitude, longitude and
altitude, and the trolley's travel along the guides or the fly-out's downrange/height to
that frame; ``vehicle`` gives the aircraft's state (``plugin_api.events.VehicleState``) at
any time: on the trolley, flying out after separation, then circling over the site.
Imports ``model`` and ``plugin_api`` only, never rclpy.
"""

"""The ROS 2 node (``ros2 run catapult_twin sim``): parameters, the twin loop, telemetry, commands.

Imports ``plugin_api``, ``log`` (CDR encoding), ``model`` and rclpy; plug-ins (``mavlink``, ``log``)
are loaded by name at start (``plugin_api.observers.PLUGINS``), never imported here.
"""

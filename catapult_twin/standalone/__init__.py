"""The MAVLink-only twin (``catapult-twin sim --no-ros``): the core and its plug-ins, no ROS graph.

Imports ``twin``, ``topics``, ``plugin_api``, ``log`` (CDR), ``model`` and the ROS message
classes (no middleware), never rclpy; the plug-ins are loaded by name.

| file | concern |
|---|---|
| ``main`` | the command line: arguments, one-line errors with exit 2, signals, exit 0 |
| ``params_file`` | the node's parameter files and ``-p KEY:=VALUE`` read and validated without ROS |
| ``runner`` | ``StandaloneTwin``: the core on a wall clock with the plug-ins; every topic to them as CDR |
"""

"""The ROS 2 node (``ros2 run catapult_twin sim``): the core (``twin``) with ROS around it.

Imports ``twin``, ``topics``, ``plugin_api``, ``log`` (CDR encoding), ``model`` and rclpy;
plug-ins (``mavlink``, ``log``) are loaded by name at start (``plugin_api.observers.PLUGINS``),
never imported here. Only ROS work lives here; the launch logic is the core's.

| file | concern |
|---|---|
| ``main`` | the ``sim`` entry point: rclpy init, the executor, signals, shutdown |
| ``twin_node`` | ``CatapultNode``: its parts put together; its docstring explains the threads and the timing |
| ``parameters`` | declaring the parameters, the start values checked, the on-set / post-set callbacks; ``StartupError`` |
| ``commands`` | the services and ``request`` (ROS and plug-ins alike) into the twin thread |
| ``node_clock`` | the twin's clock on the node: ROS time (``use_sim_time``) or its own scaled clock |
| ``telemetry`` | ``RosPublisher``: the publishers, every message to the observers as CDR bytes, ``/clock`` |
| ``diagnostics`` | ``/diagnostics``: the core's statuses, the clock, the name, the observers' entries |
| ``sim_clock`` | the ``/clock`` door: bad stamps refused and counted; a stopped or backwards clock reported |
| ``name_check`` | one name, one twin (a taken name at start: exit 2; a clash later: ERROR) |
| ``ros_interfaces``, ``ros_params`` | the topic table with rclpy QoS profiles; the parameter descriptors |
"""

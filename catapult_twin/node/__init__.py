"""The ROS 2 node (``ros2 run catapult_twin sim``): parameters, the twin loop, telemetry, commands.

Imports ``plugin_api``, ``log`` (CDR encoding), ``model`` and rclpy; plug-ins (``mavlink``, ``log``)
are loaded by name at start (``plugin_api.observers.PLUGINS``), never imported here.

- ``main``: the ``sim`` entry point: rclpy init, the executor, signals, shutdown.
- ``twin_node``: ``CatapultNode`` (construction, observer hooks, close) from the mixins below; the threads and timing.
- ``parameters``: declaring, validating (in the twin thread) and applying parameters and faults; ``StartupError``.
- ``commands``: service handlers, ``request``, arm (with ``predict``) / release / vent / abort, entering FAULT.
- ``twin_loop``: the twin thread: clock, jobs, the idle and stepping loops, due steps, separation, settling.
- ``telemetry``: ``_publish``, the seven telemetry streams, /clock, the prediction and the launch report.
- ``markers``: ``~/markers`` (visualization_msgs/MarkerArray) from ``scene`` (the launcher to scale, ROS-free).
- ``diagnostics``: the /diagnostics message (state, config, loop, faults, observers' entries).
- ``timing``: the twin thread's periods and budgets, and the ROS time helpers.
- ``sim_clock``: the /clock door (bad stamps refused and counted) and the watch on a stopped or backwards clock.
- ``name_check``: one name, one twin (a taken name at start: exit 2; a clash later: ERROR).
- ``injected_stall``: test only, a stall of the twin thread from the environment.
- ``state_machine``, ``step_schedule``, ``charging``, ``faults``, ``cpu_latency``: the controller's parts, ROS-free.
- ``ros_interfaces``, ``ros_params``, ``telemetry_cdr``: topic / service / parameter definitions, CDR layouts.
"""

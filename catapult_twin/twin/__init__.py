"""The twin's core, ROS-free: the launch controller and its parts, driven by explicit time.

Imports ``model`` and ``plugin_api`` only (numpy, the standard library), never ROS: the ROS
node (``node``), the MAVLink-only twin (``standalone``) and the in-process twin of the test kit
(``client.in_process``) are its adapters.

| file | concern |
|---|---|
| ``core`` | ``Twin``: state machine, charge, arm check, release, physics steps, separation, settling, faults, report |
| ``launch`` | ``LaunchRecord``: one launch from arm to vent (its parameters, faults, charge, stepper, events told) |
| ``outlet`` | ``Outlet``: what the core gives to be published (the base ignores it all); ``NullLog`` |
| ``state_machine`` | states, transitions and the (state, command) table (msg_docs/state_machine.md) |
| ``charging`` | the compressor charging the receiver |
| ``faults`` | fault injection keys and effects (msg_docs/faults.md) |
| ``keys`` | the twin's keys besides the physics (``NODE_KEYS``), one check of any value, the parameter tables |
| ``step_schedule`` | fixed physics steps locked to a clock: what is due, lateness, stalls |
| ``realtime`` | ``TwinThread``: the real-time driver of a core on a wall clock (jobs, idle and stepping loops) |
| ``timing`` | the real-time loop's wall periods and budgets |
| ``cpu_latency`` | the PM QoS CPU latency request held while the physics runs |
| ``injected_stall`` | test only: a stall of the twin thread injected through the environment |
| ``scene`` | the launcher's geometry drawn to scale (``~/markers``) |
| ``site`` | the site's east-north-up frame <-> WGS-84 (tangent plane to second order), the guides and the flight along the azimuth |
| ``aircraft`` | ``Aircraft``: what the core tells its vehicle each physics step and telemetry round; ``on_vehicle`` with ``ready_to_arm`` |
| ``vehicle`` | ``Vehicle``: the aircraft's ``VehicleState`` on the trolley, in the climb-out, the loiter, after a reset |
| ``signals`` | ``StopSignals``: SIGINT / SIGTERM ask a driver to stop, a second one ends the process |
"""

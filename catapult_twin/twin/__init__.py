"""The twin's core, ROS-free: the launch controller and its parts, driven by explicit time.

Imports ``model`` and ``plugin_api`` only (numpy, the standard library), never ROS: the ROS
node (``node``), the MAVLink-only twin (``standalone``) and the in-process twin of the test kit
(``client.in_process``) are its adapters.

| file | concern |
|---|---|
| ``core.py`` | ``Twin``: state machine, charge, arm check, release, physics steps, separation, settling, faults, report |
| ``launch.py`` | ``LaunchRecord``: one launch from arm to vent (its parameters, faults, charge, stepper, events told) |
| ``outlet.py`` | ``Outlet``: what the core gives to be published; ``RecordingOutlet`` keeps it (tests) |
| ``state_machine.py`` | states, transitions and the (state, command) table (msg_docs/state_machine.md) |
| ``charging.py`` | the compressor charging the receiver |
| ``faults.py`` | fault injection keys and effects (msg_docs/faults.md) |
| ``keys.py`` | the twin's keys besides the physics (``NODE_KEYS``), one check of any value, the parameter tables |
| ``step_schedule.py`` | fixed physics steps locked to a clock: what is due, lateness, stalls |
| ``realtime.py`` | ``TwinThread``: the real-time driver of a core on a wall clock (jobs, idle and stepping loops) |
| ``timing.py`` | the real-time loop's wall periods and budgets |
| ``cpu_latency.py`` | the PM QoS CPU latency request held while the physics runs |
| ``injected_stall.py`` | test only: a stall of the twin thread injected through the environment |
| ``scene.py`` | the launcher's geometry drawn to scale (``~/markers``) |
"""

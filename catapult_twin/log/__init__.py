"""The MCAP launch log (node plug-in ``launch_log``) and what reads it back: one file per launch.

Imports ``plugin_api`` and ``model``; never the node. The reader (``reader``, ``files``,
``physics_channel``) runs without ROS.

- ``launch_log``: the plug-in: one MCAP file per launch, as ``ros2 bag record`` writes it.
- ``launch_file``: the file being written: chunks, the locked ``.part``, finishing.
- ``background_file``: a file whose writes run on a thread of their own (the twin thread never
  waits for the disk).
- ``settings``: the plug-in's parameters, validated.
- ``mcap_writer``: a lean chunked MCAP writer for the hot path (why not the ``mcap`` library's:
  its docstring).
- ``bag_metadata``: rosbag2's metadata record.
- ``cdr``, ``msg_definitions``, ``qos_yaml``: exact CDR bytes, ``ros2msg`` schemas, rosbag2's QoS YAML.
- ``physics_channel``: the log-only full-rate physics channel.
- ``mavlink_channel``: the log-only channel of the raw MAVLink frames sent and received.
- ``files``: file naming and rotation.
- ``salvage``: a killed node's ``.mcap.part`` made into a complete file.
- ``salvager``: the plug-in's care of its directory: checked at start, salvage, leftovers
  removed, retries.
- ``reader``: reading a launch back, one-line errors for bad files.
- ``replay``: ``replay FILE.mcap``: republish a launch into ROS 2.
"""

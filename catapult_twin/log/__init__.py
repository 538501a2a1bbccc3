"""The MCAP launch log (node plug-in ``launch_log``) and what reads it back: one file per launch.

Lives here: the plug-in and its parts (settings, the file being written, the chunked MCAP
writer, CDR, message definitions, QoS YAML, the ``rosbag2`` record), file naming, salvage
(and ``logged``: what a file's own messages say of its end), the ROS-free reader and ``replay``. Imports ``plugin_api`` and ``model``; never the node.
The reader (``reader``, ``files``, ``physics_channel``) runs without ROS.
"""

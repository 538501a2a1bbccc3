"""The test kit for ground-station teams: drive a running twin from Python, pytest and YAML (docs/testing.md).

Imports: rclpy and the message packages, ``catapult_twin.node.ros_interfaces`` (the node's
topic and service names, QoS), ``catapult_twin.model`` (parameter schema, LaunchResult
fields), the twin's key tables (``twin.keys``, ``twin.faults``, the plug-ins' ``PARAMETERS``:
which parameters are doubles), ``catapult_twin.mavlink`` (the signing key file, the heartbeat's
state numbers), PyYAML and pymavlink's v2 dialect (scenario files, the ``mavlink`` steps' ground
station), pytest (the plug-in only); never the node implementation (``node.twin_node`` and the rest of ``node``): the
client talks to the node only over ROS 2 (and MAVLink), as a ground station would; only
``in_process`` runs the core itself.
Imported lazily: ``import catapult_twin.client`` loads no rclpy (pytest loads the plug-in
in every run).

- ``twin_client``: ``TwinClient``, one method per command, waits with a timeout, its own rclpy
  Context and executor thread (thread-safe; the caller never spins).
- ``in_process``: ``InProcessTwin``, the twin's core in this process in virtual time with
  ``TwinClient``'s methods (imports the core, ``twin`` and ``standalone.params_file``, never rclpy).
- ``records``: what the client hands back and keeps: command answers, diagnostic statuses, the
  received messages.
- ``errors``: ``TwinTimeoutError`` (what, how long, last state), ``TwinFaultError``,
  ``ParameterRefusedError``.
- ``process``: the twin (``python -m catapult_twin sim``) as a child process on a private domain,
  started, watched and stopped by its PID: ``TwinProcess`` (the kit's settings), ``RawTwinProcess``
  (exactly the ROS arguments given; ``wait``, any stop signal).
- ``ros_probe``: ``RosProbe``, the raw ROS side for what ``TwinClient`` does not cover: any topic
  (recording subscriptions), any service, parameters on any node, the graph; every wait bounded.
- ``domains``: private ROS_DOMAIN_IDs claimed with a lock file, and the localhost-only DDS
  environment (the repo's test suite uses the same module).
- ``pytest_plugin``: the ``catapult_twin`` factory fixture (``pytest11`` entry point).
- ``gcs``: ``GroundStation``, a MAVLink 2 ground station for tests: signing, every message kept
  with its arrival stamps, bounded waits, commands with their COMMAND_ACK (also the scenario
  files' ``mavlink`` steps); ``gcs_socket``: its UDP/TCP socket, UDP with kernel arrival stamps.
- ``scenario_file``, ``scenario``, ``junit``: YAML scenario files: parsing with line numbers, the
  runner, JUnit XML (``catapult-twin scenario``).
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "CommandResult",
    "DiagnosticStatus",
    "ParameterRefusedError",
    "TwinClient",
    "TwinError",
    "TwinFaultError",
    "TwinTimeoutError",
]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from . import twin_client

        return getattr(twin_client, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

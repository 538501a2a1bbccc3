"""The plug-in contract between the node and its observers (the MAVLink link, the launch log).

Imports ``model`` only, so plug-ins never import the node.

- ``events``: ``TwinObserver``, the hooks a plug-in receives (state, samples, launch end,
  diagnostics, the aircraft's ``VehicleState``), and ``CommandRequest`` / ``CommandAnswer``.
- ``observers``: ``PLUGINS``, ``ParamSpec``, ``ObserverContext``: how plug-ins are found,
  configured and loaded by name.
"""

"""The plug-in contract between the node and its observers (the MAVLink link, the launch log).

Lives here: the events and hooks a plug-in receives (``events``, with the aircraft's ``VehicleState``) and how plug-ins are found,
configured and loaded (``observers``). Imports ``model`` only, so plug-ins never import the node.
"""

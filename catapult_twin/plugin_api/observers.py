"""Plug-ins the node loads beside its ROS interfaces (MAVLink link, MCAP launch log, ...).

A plug-in is a module listed in ``PLUGINS`` with

- ``PARAMETERS``: a tuple of ``ParamSpec`` — ROS parameters the node declares for it
  (documented in msg_docs/parameters.md like every other parameter);
- ``create(values, context) -> TwinObserver``: build the observer from those parameters'
  values (dotted name -> value) and the node's ``ObserverContext``.

Plug-ins never import rclpy node classes; they get all they need through the context and
the ``TwinObserver`` hooks, so they can be tested without a node.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .events import CommandRequest, TwinObserver

#: Modules of the plug-ins the node loads, in order.
PLUGINS: list[str] = ["catapult_twin.mavlink.link", "catapult_twin.log.launch_log"]


@dataclass(frozen=True)
class ParamSpec:
    """A ROS parameter a plug-in needs."""

    name: str  #: dotted, e.g. "mavlink.url"
    default: Any  #: its type is the parameter's type (float defaults are floats)
    description: str  #: with the unit
    lo: float | None = None  #: inclusive range for numbers
    hi: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = True  #: read once at start; False: settable, the plug-in's reconfigure() is called


@dataclass(frozen=True)
class ObserverContext:
    """What the node gives a plug-in."""

    node_name: str  #: e.g. "catapult" or "pad2"
    namespace: str  #: node namespace, e.g. "/"
    boot_ns: int  #: node clock at start, ns (MAVLink time_boot_ms counts from here)
    now_ns: Callable[[], int]  #: the node clock now, ns
    request: CommandRequest  #: drive the state machine (same as the ROS services)
    logger: Any  #: an rclpy logger (info/warn/error)
    #: ``mavlink_frame(direction, data, stamp_ns)``: report a raw MAVLink frame ("sent" or
    #: "received"); the node passes it to every observer's ``on_mavlink_frame`` (default: dropped).
    mavlink_frame: Callable[[str, bytes, int], None] = lambda direction, data, stamp_ns: None

    @property
    def fully_qualified_name(self) -> str:
        """The node's full name, as rclpy's ``get_fully_qualified_name()``: "/catapult", "/pad2/catapult".

        Plug-ins name their /diagnostics statuses with it, as the core does ("/catapult: state"),
        so two twins of one name in different namespaces do not collide.
        """
        return f"{(self.namespace or '/').rstrip('/')}/{self.node_name}"


def load_plugins() -> list[Any]:
    """The plug-in modules."""
    return [importlib.import_module(name) for name in PLUGINS]


def create_observers(values: dict[str, Any], context: ObserverContext) -> list[TwinObserver]:
    """One observer per plug-in, from the declared parameters' values."""
    return [module.create(values, context) for module in load_plugins()]


#: The hooks of ``TwinObserver`` (methods the node calls).
HOOKS: tuple[str, ...] = tuple(name for name in vars(TwinObserver) if not name.startswith("_"))


def hook_table(observers: list[Any]) -> dict[str, list[Any]]:
    """For each hook, the observers that implement it: a ``TwinObserver`` subclass that keeps
    the base class's no-op is left out (the node calls ``on_sample`` 1,000 times a second)."""
    table: dict[str, list[Any]] = {}
    for hook in HOOKS:
        base = getattr(TwinObserver, hook)
        table[hook] = [
            obs
            for obs in observers
            if callable(getattr(obs, hook, None)) and (getattr(type(obs), hook, None) is not base or hook in vars(obs))
        ]
    return table

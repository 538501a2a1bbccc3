"""The node's ROS parameters: declared at start, validated in the twin thread, then applied.

At start the values given (``-p``, ``--params-file``) are checked before anything is declared:
an unknown name or a bad value is a ``StartupError`` (one line, exit status 2), in the words
of the offline CLI (``config.unknown_key``, the keys' own checks: ``twin.keys.check_value``).
A set at run time is validated by the core (``Twin.refusal``) in the twin thread and, once rclpy
has stored it, applied there (``Twin.apply``); arm waits in between. The keys and their
meanings live in ``model.config``, ``twin/keys.py`` and ``twin/faults.py``; the descriptors in
``ros_params.py``.
"""

from __future__ import annotations

import traceback
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.parameter import Parameter

from ..model import config
from ..model.config import ConfigError
from ..plugin_api import observers as plugins
from ..twin.faults import FAULT_KEYS, FaultError
from ..twin.keys import NODE_KEYS, check_value, known_keys, preset_values
from ..twin.state_machine import SAFE
from .ros_params import fault_descriptor, node_descriptor, physics_descriptor, plugin_descriptor

#: Parameters that ROS itself reads from the overrides without this node declaring them: a
#: publisher's QoS (rclpy's qos_overriding_options; the node's publishers take none, so these
#: change nothing, but a launch file may give them to every node). ``use_sim_time`` and
#: ``start_type_description_service`` are declared by rclpy's Node before ours are.
ROS_PARAMETER_PREFIXES = ("qos_overrides.",)


class StartupError(Exception):
    """The node cannot start with this configuration (message names key, value and range)."""


class UnknownParameterError(ParameterNotDeclaredException):
    """A set of a parameter this node does not have; the message names it and the nearest key.

    A ParameterNotDeclaredException (rclpy's parameter service answers it as a refusal with
    ``str(exc)`` as the reason), with one plain sentence instead of rclpy's list.
    """

    def __init__(self, names: list[str], known: list[str]):
        Exception.__init__(self, "; ".join(f"{config.unknown_key(name, None, known)} (not a parameter of this node)" for name in names))


def declare(node) -> tuple[dict[str, Any], dict]:
    """Check the overrides, declare every parameter; (key -> value of the twin's keys, plug-in specs).

    StartupError naming the key, the value and the range on an unknown key or a bad value.
    """
    specs = {spec.name: spec for module in plugins.load_plugins() for spec in module.PARAMETERS}
    _check_overrides(node, specs)
    preset = preset_values()
    for key in config.SCHEMA.values():
        node.declare_parameter(key.name, preset[key.name], physics_descriptor(key))
    for key in NODE_KEYS:
        node.declare_parameter(key.name, key.default, node_descriptor(key))
    for spec in specs.values():
        node.declare_parameter(spec.name, spec.default, plugin_descriptor(spec))
    for fk in FAULT_KEYS:
        node.declare_parameter(fk.name, fk.default, fault_descriptor(fk))
    names = [*config.SCHEMA, *(k.name for k in NODE_KEYS), *(fk.name for fk in FAULT_KEYS)]
    values = {name: node.get_parameter(name).value for name in names}
    try:
        for spec in specs.values():
            check_value(spec.name, node.get_parameter(spec.name).value, specs)
    except (ConfigError, FaultError) as exc:
        raise StartupError(str(exc)) from None
    return values, specs


def _check_overrides(node, specs: dict) -> None:
    """Refuse the start values (``-p``, ``--params-file``) this node would not take, before declaring.

    rclpy uses an override only when its name is declared and drops the rest unread, and
    its own refusal of a value is a long message: here every override must be one of our
    keys (or ROS's own), and every value passes the same check as a set at run time, so
    the one line names the key, the value and the allowed range. A value of the other
    number type (``-p uav.mass:=50``) is taken in the key's type, as the offline CLI does.
    """
    known = [*known_keys(specs), *node._parameters]
    overrides = node._parameter_overrides
    for name in sorted(overrides):  # sorted: the same key is named first on every start
        if name not in known and not name.startswith(ROS_PARAMETER_PREFIXES):
            raise StartupError(str(config.unknown_key(name, overrides[name].value, known)))
    for name in sorted(overrides):
        value = overrides[name].value
        try:
            checked = check_value(name, value, specs)
        except (ConfigError, FaultError) as exc:
            raise StartupError(str(exc)) from None
        if type(checked) is not type(value):
            overrides[name] = Parameter(name, value=checked)


class NodeParameters:
    """The on-set and post-set callbacks: validate in the twin thread, then apply there."""

    def __init__(self, node, twin, thread, clock, specs: dict):
        self.node, self.twin, self.thread, self.clock = node, twin, thread, clock
        self.specs = specs
        self.pending = False  # validated, not yet applied: arm waits (retry later)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def undeclared_error(self, names: list[str]) -> UnknownParameterError:
        """The refusal of a set of names this node does not have."""
        return UnknownParameterError(names, list(self.node._parameters))

    def _validate(self, parameters) -> SetParametersResult:
        """on-set callback: refuse the whole set if any value is wrong or not settable now."""
        try:
            return self.thread.run(self._validate_in_twin, parameters)
        except TimeoutError as exc:  # withdrawn, never ran: nothing set, arm not held
            self.node.get_logger().warning(f"parameter set not done: {exc}")
            return SetParametersResult(successful=False, reason=f"not set: {exc}; nothing changed, try again")
        except Exception as exc:  # never take the executor down with a parameter request
            self.node.get_logger().error(f"parameter validation failed: {exc!r}\n{traceback.format_exc()}")
            return SetParametersResult(successful=False, reason=f"validation failed inside the twin: {exc!r}")

    def _validate_in_twin(self, parameters) -> SetParametersResult:
        """Validate (nothing applied here); on success hold arm until the post-set applies them."""
        reason = None
        for p in parameters:
            if p.name == "use_sim_time":
                reason = self._sim_time_refusal(p.value)
                if reason:
                    break
        if reason is None:
            reason = self.twin.refusal({p.name: p.value for p in parameters if p.name != "use_sim_time"}, self.specs)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        self.pending = True
        return SetParametersResult(successful=True)

    def _sim_time_refusal(self, value) -> str | None:
        """Why ``use_sim_time`` cannot be switched to ``value`` now (None: it can).

        A switch swaps the node clock under the launch: mid-launch it froze the physics.
        """
        state = self.twin.state
        if state != SAFE:
            return f"use_sim_time can be set only in SAFE (state is {state}); abort or reset first"
        if value is True and self.twin.time_scale != 1.0:
            return (
                f"use_sim_time = true: time_scale = {self.twin.time_scale:g} makes this node the /clock source; "
                "it cannot also follow /clock"
            )
        return None

    def _apply(self, parameters) -> None:
        """Post-set callback: the values passed validation and are stored; take them into use."""
        try:
            self.thread.run(self._apply_in_twin, parameters, withdraw=False)  # rclpy has stored them: they must apply
        except TimeoutError as exc:
            self.node.get_logger().error(f"applying parameters: {exc}; arm waits for them")
        except Exception as exc:
            self.node.get_logger().error(f"applying parameters failed: {exc!r}\n{traceback.format_exc()}")

    def _apply_in_twin(self, parameters) -> None:
        self.pending = False
        names = {p.name for p in parameters}
        self.twin.apply({p.name: p.value for p in parameters}, self.clock.now_ns())
        if "use_sim_time" in names:
            self.clock.switched()
        changed = {p.name: p.value for p in parameters if p.name in self.specs}
        if changed:
            for obs in self.twin.observers:
                reconfigure = getattr(obs, "reconfigure", None)
                if reconfigure is not None:
                    self.twin.call(obs, "reconfigure", reconfigure, changed)
        self.node.get_logger().info("parameters set: " + ", ".join(f"{p.name}={p.value!r}" for p in parameters))

"""Parameters of the node: declared at start, validated in the twin thread, then applied.

At start the values given (``-p``, ``--params-file``) are checked before anything is declared:
an unknown name or a bad value is a ``StartupError`` (one line, exit status 2), in the words
of the offline CLI (``config.unknown_key``, the keys' own checks: ``check_value``).

Also the ``fault.*`` parameters taken into use, and the physics of the next launch
(``launch_params``: the parameters with the worn seal of ``fault.piston_gap``). The keys and
their descriptors live in ``ros_params.py``, ``model.config`` and ``faults.py``.
"""

from __future__ import annotations

import traceback
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.parameter import Parameter

from ..model import CatapultParams, config
from ..model.config import ConfigError
from ..plugin_api import observers as plugins
from .faults import FAULT_KEYS, FaultConfig, FaultError, PressureSensor, check_fault
from .ros_params import (
    AT_START,
    NODE_KEY,
    NODE_KEYS,
    SAFE_ONLY,
    check_plugin_value,
    fault_descriptor,
    node_descriptor,
    physics_descriptor,
    plugin_descriptor,
    preset_values,
)
from .state_machine import SAFE
from .twin_loop import JobWithdrawnError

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


def check_value(name: str, value: Any, plugin_specs: dict) -> Any:
    """``value`` in the type of parameter ``name``, or ConfigError/FaultError naming value and range.

    The one check of a single value, at start (the overrides) and on every set; the physics
    cross-checks on the whole set are ``config.build``'s.
    """
    if name in config.SCHEMA:
        return config.SCHEMA[name].check(value)
    if name in NODE_KEY:
        return NODE_KEY[name].check(value)
    if name in plugin_specs:
        return check_plugin_value(plugin_specs[name], value)
    if name.startswith("fault."):
        return check_fault(name, value)
    return value


class ParametersMixin:
    """Declaring, validating and applying the parameters (a part of ``CatapultNode``).

    Sets ``_params``, ``_flat``, ``_plugin_specs``, ``_fault_cfg``, ``_sensor``, ``_time_scale`` and the
    node keys (``_physics_dt``, ``_publish_rate``, ...). Relies on the node for ``_sm``,
    ``_observers``, ``_schedule``, ``_pressure``, ``_temperature``, ``_params_pending`` and on
    ``_in_twin``, ``_new_schedule``, ``_notify``, ``_call``, ``now_ns`` and rclpy's ``Node``.
    """

    # --- parameters ---------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        self._plugin_specs = {spec.name: spec for module in plugins.load_plugins() for spec in module.PARAMETERS}
        self._check_overrides()
        preset = preset_values()
        for key in config.SCHEMA.values():
            self.declare_parameter(key.name, preset[key.name], physics_descriptor(key))
        for key in NODE_KEYS:
            self.declare_parameter(key.name, key.default, node_descriptor(key))
        for spec in self._plugin_specs.values():
            self.declare_parameter(spec.name, spec.default, plugin_descriptor(spec))
        for fk in FAULT_KEYS:
            self.declare_parameter(fk.name, fk.default, fault_descriptor(fk))
        self._flat = {name: self.get_parameter(name).value for name in config.SCHEMA}
        try:
            self._params: CatapultParams = config.build(self._flat)
            for key in NODE_KEYS:
                key.check(self.get_parameter(key.name).value)
            for spec in self._plugin_specs.values():
                check_plugin_value(spec, self.get_parameter(spec.name).value)
            self._fault_cfg = FaultConfig.from_values({fk.name: self.get_parameter(fk.name).value for fk in FAULT_KEYS})
        except (ConfigError, FaultError) as exc:
            raise StartupError(str(exc)) from None
        cfg = self._fault_cfg
        self._sensor_setting = (cfg.pressure_sensor, cfg.pressure_noise_std, cfg.seed)
        self._sensor = PressureSensor(*self._sensor_setting)
        self._read_node_keys()
        self._time_scale = float(self.get_parameter("time_scale").value)
        if self._time_scale != 1.0 and self.get_parameter("use_sim_time").value:
            raise StartupError(
                f"time_scale = {self._time_scale:g} makes this node the /clock source; it cannot also follow "
                "/clock (use_sim_time = true): use time_scale = 1.0 with use_sim_time"
            )

    def _check_overrides(self) -> None:
        """Refuse the start values (``-p``, ``--params-file``) this node would not take, before declaring.

        rclpy uses an override only when its name is declared and drops the rest unread, and
        its own refusal of a value is a long message: here every override must be one of our
        keys (or ROS's own), and every value passes the same check as a set at run time, so
        the one line names the key, the value and the allowed range. A value of the other
        number type (``-p uav.mass:=50``) is taken in the key's type, as the offline CLI does.
        """
        known = [*config.SCHEMA, *NODE_KEY, *self._plugin_specs, *(fk.name for fk in FAULT_KEYS), *self._parameters]
        overrides = self._parameter_overrides
        for name in sorted(overrides):  # sorted: the same key is named first on every start
            if name not in known and not name.startswith(ROS_PARAMETER_PREFIXES):
                raise StartupError(str(config.unknown_key(name, overrides[name].value, known)))
        for name in sorted(overrides):
            value = overrides[name].value
            try:
                checked = check_value(name, value, self._plugin_specs)
            except (ConfigError, FaultError) as exc:
                raise StartupError(str(exc)) from None
            if type(checked) is not type(value):
                overrides[name] = Parameter(name, value=checked)

    def _read_node_keys(self) -> None:
        self._free_air_flow = float(self.get_parameter("compressor.free_air_flow").value)
        self._publish_rate = float(self.get_parameter("publish_rate").value)
        self._physics_dt = float(self.get_parameter("physics_dt").value)
        self._loop_period = float(self.get_parameter("loop_period").value)
        self._max_accel_g = float(self.get_parameter("uav.max_accel_g").value)
        self._min_launch_speed = float(self.get_parameter("uav.min_launch_speed").value)
        self._min_speed_margin = float(self.get_parameter("uav.min_speed_margin").value)
        self._charge_instant = bool(self.get_parameter("charge.instant").value)

    def set_parameters_atomically(self, parameter_list):
        """As rclpy's, but a refusal for a wrong type names the parameter and its value.

        rclpy checks the declared type before our callback and answers only "Wrong parameter
        type, expected 'Type.DOUBLE' got 'Type.STRING'"; the operator must see which one.
        Undeclared names are refused naming them (rclpy's message lists none).
        """
        undeclared = [p.name for p in parameter_list if not self.has_parameter(p.name)]
        if undeclared:  # rclpy's own exception lists [] here; the operator needs the names
            raise UnknownParameterError(undeclared, list(self._parameters))
        result = super().set_parameters_atomically(parameter_list)
        if not result.successful and result.reason.startswith("Wrong parameter type"):
            wrong = [
                f"{p.name} = {p.value!r}"
                for p in parameter_list
                if self.has_parameter(p.name) and p.type_ != self.get_parameter(p.name).type_
            ]
            result.reason = f"{', '.join(wrong)}: {result.reason}" if wrong else result.reason
        return result

    def _validate_parameters(self, parameters) -> SetParametersResult:
        """on-set callback: refuse the whole set if any value is wrong or not settable now."""
        try:
            return self._in_twin(self._validate_in_twin, parameters)
        except JobWithdrawnError as exc:  # never ran: nothing set, arm not held (issue 13)
            self.get_logger().warn(f"parameter set not done: {exc}")
            return SetParametersResult(successful=False, reason=f"not set: {exc}; nothing changed, try again")
        except Exception as exc:  # never take the executor down with a parameter request
            self.get_logger().error(f"parameter validation failed: {exc!r}\n{traceback.format_exc()}")
            return SetParametersResult(successful=False, reason=f"validation failed inside the twin: {exc!r}")

    def _validate_in_twin(self, parameters) -> SetParametersResult:
        """Validate (nothing applied here); on success hold arm until the post-set applies them."""
        result = self._check_parameters(parameters)
        if result.successful:
            self._params_pending = True
        return result

    def _check_parameters(self, parameters) -> SetParametersResult:
        physics = {}
        for p in parameters:
            settable = SAFE_ONLY if p.name in config.SCHEMA else None
            if p.name in NODE_KEY:
                settable = NODE_KEY[p.name].settable
            if settable == SAFE_ONLY and self._sm.state != SAFE:
                return SetParametersResult(
                    successful=False,
                    reason=f"{p.name} can be set only in SAFE (state is {self._sm.state}); abort or reset first",
                )
            if settable == AT_START:
                return SetParametersResult(successful=False, reason=f"{p.name} is read at start only")
            if p.name == "use_sim_time":
                refusal = self._sim_time_refusal(p.value)
                if refusal:
                    return SetParametersResult(successful=False, reason=refusal)
            try:
                value = check_value(p.name, p.value, self._plugin_specs)
                if p.name in config.SCHEMA:
                    physics[p.name] = value
            except (ConfigError, FaultError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if physics:
            try:
                config.build({**self._flat, **physics})  # cross-checks on the whole new set
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _sim_time_refusal(self, value) -> str | None:
        """Why ``use_sim_time`` cannot be switched to ``value`` now (None: it can).

        A switch swaps the node clock under the launch: mid-launch it froze the physics (issue 13).
        """
        if self._sm.state != SAFE:
            return f"use_sim_time can be set only in SAFE (state is {self._sm.state}); abort or reset first"
        if value is True and self._time_scale != 1.0:
            return (
                f"use_sim_time = true: time_scale = {self._time_scale:g} makes this node the /clock source; "
                "it cannot also follow /clock"
            )
        return None

    def _apply_parameters(self, parameters) -> None:
        """Post-set callback: the values passed validation and are stored; take them into use."""
        try:
            self._in_twin(self._apply_in_twin, parameters, withdraw=False)  # rclpy has stored them: they must apply
        except TimeoutError as exc:
            self.get_logger().error(f"applying parameters: {exc}; arm waits for them")
        except Exception as exc:
            self.get_logger().error(f"applying parameters failed: {exc!r}\n{traceback.format_exc()}")

    def _apply_in_twin(self, parameters) -> None:
        self._params_pending = False
        names = {p.name for p in parameters}
        physics = {p.name: p.value for p in parameters if p.name in config.SCHEMA}
        if physics:
            self._flat.update(physics)
            self._params = config.build(self._flat)
            if self._sm.state == SAFE:
                self._pressure = self._params.environment.ambient_pressure
                self._temperature = self._params.environment.temperature
        old_dt = self._physics_dt
        self._read_node_keys()
        if self._physics_dt != old_dt:
            self._schedule = self._new_schedule()
        if any(name.startswith("fault.") for name in names):
            self._apply_faults()
        if "use_sim_time" in names:
            self._clock_monitor.activated(self.get_clock().ros_time_is_active)
        changed = {name: self.get_parameter(name).value for name in names if name in self._plugin_specs}
        if changed:
            for obs in self._observers:
                reconfigure = getattr(obs, "reconfigure", None)
                if reconfigure is not None:
                    self._call(obs, "reconfigure", reconfigure, changed)
        self.get_logger().info("parameters set: " + ", ".join(f"{p.name}={p.value!r}" for p in parameters))

    def _apply_faults(self) -> None:
        """Take the ``fault.*`` parameters into use; tell the observers of each newly switched on."""
        old = dict(self._fault_cfg.active())
        cfg = FaultConfig.from_values({fk.name: self.get_parameter(fk.name).value for fk in FAULT_KEYS})
        self._fault_cfg = cfg
        sensor = (cfg.pressure_sensor, cfg.pressure_noise_std, cfg.seed)
        if sensor != self._sensor_setting:  # the noise restarts from the seed only when the sensor changes
            self._sensor.configure(*sensor)
            self._sensor_setting = sensor
        now = self.now_ns()
        for name, text in cfg.active():
            if old.get(name) != text:
                self.get_logger().warn(f"fault injected: {name}: {text}")
                self._notify("on_fault", name, f"injected: {text}", now)

    def launch_params(self) -> CatapultParams:
        """The physics of the next launch: the parameters with the worn seal of fault.piston_gap."""
        gap = self._fault_cfg.piston_gap
        if gap > self._params.cylinder.piston_gap:
            return config.build({**self._flat, "cylinder.piston_gap": gap})
        return self._params


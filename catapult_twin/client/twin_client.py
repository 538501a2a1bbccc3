"""``TwinClient``: drive one running twin over ROS 2, one method per command, every wait bounded.

Modelled on Nav2's ``BasicNavigator`` (a method per command, the client spins itself) with a
timeout on every wait. The client owns an rclpy ``Context`` (domain and discovery of its own,
no signal handlers) and a ``SingleThreadedExecutor`` spinning in a daemon thread; every
public method may be called from any thread. It talks to the node only through its documented
interfaces (msg_docs/topics.md, services.md, parameters.md), as a ground station would.

Usage::

    with TwinClient("/catapult", domain=7) as twin:
        assert twin.arm().success
        twin.wait_for_state("ARMED", timeout=5.0)
        twin.release()
        speed = twin.launch_speed(timeout=5.0)  # m/s
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from ..model.results import NUMERIC_FIELDS, RESULT_FIELDS
from ..node.ros_interfaces import LATCHED, STREAM
from ..plugin_api import events
from .errors import ParameterRefusedError, TwinError, TwinFaultError, TwinTimeoutError
from .records import CommandMethods, CommandResult, DiagnosticStatus, Recorder, float_or_none, level_of, state_reached

#: LaunchResult fields that are text on ~/launch_report (the rest are numbers).
TEXT_FIELDS = tuple(f for f in RESULT_FIELDS if f not in NUMERIC_FIELDS)

__all__ = [
    "CommandResult",
    "DiagnosticStatus",
    "ParameterRefusedError",
    "TwinClient",
    "TwinError",
    "TwinFaultError",
    "TwinTimeoutError",
]

#: The node's states (msg_docs/state_machine.md), defined once in ``plugin_api.events``.
STATES = events.STATES
#: States that begin a launch: a launch speed or report received before one of them is stale.
LAUNCH_START_STATES = (events.CHARGING, events.ARMED)
#: Commands (Trigger services ``<node>/<command>``).
COMMANDS = events.COMMANDS  # each a Trigger service <node>/<command> (msg_docs/services.md)
#: Longest executor wait, s: close() is noticed within this.
SPIN_PERIOD = 0.1
#: Longest wait for the reason of a FAULT, s: it comes with the next /diagnostics (1 Hz).
FAULT_TEXT_WAIT = 1.5
#: rcl_interfaces/msg/ParameterType.PARAMETER_DOUBLE (whole numbers are coerced to it).
_TYPE_DOUBLE = 3
#: rcl reads the discovery range from the environment at context init: one init at a time.
_ENV_LOCK = threading.Lock()


class TwinClient(CommandMethods):
    """A client of one twin node. ``node`` is its fully qualified name (``/catapult``, ``/pad2``).

    ``domain``: ROS_DOMAIN_ID (default: the environment's); ``localhost``: True keeps this
    client's DDS discovery on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), None follows
    the environment. ``connect_timeout`` s: the constructor waits until the node's state and
    services are there (TwinTimeoutError otherwise; None skips the wait). ``call_timeout`` s bounds
    every service call. Close with ``close()`` or use it as a context manager.
    """

    def __init__(
        self,
        node: str = "/catapult",
        *,
        domain: int | None = None,
        localhost: bool | None = None,
        connect_timeout: float | None = 20.0,
        call_timeout: float = 10.0,
    ):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.node_name = node if node.startswith("/") else f"/{node}"
        self.call_timeout = call_timeout
        #: Set by the pytest fixture and the scenario runner: the TwinProcess this client drives.
        self.process = None
        self._rclpy = rclpy
        self._rec = Recorder()
        self._closed = False
        self._arm_seq: int | None = None  # seq when this client's latest arm() began
        self.context = rclpy.Context()
        with _ENV_LOCK:
            saved = {k: os.environ.get(k) for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY")}
            try:
                if localhost:
                    os.environ.pop("ROS_LOCALHOST_ONLY", None)
                    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
                rclpy.init(context=self.context, domain_id=domain)
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
        self._domain = self.context.get_domain_id()
        try:
            self._node = rclpy.create_node(
                f"twin_client_{os.getpid()}_{id(self):x}", context=self.context, start_parameter_services=False
            )
            self._create_entities()
            self._executor = SingleThreadedExecutor(context=self.context)
            self._executor.add_node(self._node)
            self._thread = threading.Thread(target=self._spin, name=f"TwinClient {self.node_name}", daemon=True)
            self._thread.start()
            if connect_timeout is not None:
                self.wait_ready(connect_timeout)
        except BaseException:
            self.close()
            raise

    # --- set-up and spinning -------------------------------------------------------------
    def _create_entities(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.srv import GetParameters, GetParameterTypes, SetParametersAtomically
        from rclpy.qos import QoSProfile
        from std_msgs.msg import Float64, String
        from std_srvs.srv import Trigger

        n, rec = self._node, self._rec
        latched = QoSProfile(depth=10, reliability=LATCHED.reliability, durability=LATCHED.durability)
        stream = QoSProfile(depth=10, reliability=STREAM.reliability)
        name = self.node_name

        def on_state(msg) -> None:  # CHARGING/ARMED begins a launch, whoever armed (MAVLink too)
            with rec.cond:
                rec.add(rec.states, msg.data)
                if msg.data in LAUNCH_START_STATES:
                    rec.launch_mark = rec.seq

        n.create_subscription(String, f"{name}/state", on_state, latched)
        n.create_subscription(Float64, f"{name}/launch_speed", lambda m: rec.add(rec.launch_speeds, m.data), latched)
        n.create_subscription(DiagnosticArray, f"{name}/launch_report", lambda m: rec.add(rec.reports, m), latched)
        n.create_subscription(DiagnosticArray, f"{name}/predicted_launch", lambda m: rec.add(rec.predictions, m), latched)
        prefix = f"{name}: "

        def on_diagnostics(msg) -> None:
            mine = {
                st.name[len(prefix) :]: DiagnosticStatus(level_of(st.level), st.message, {kv.key: kv.value for kv in st.values})
                for st in msg.status
                if st.name.startswith(prefix)
            }
            if mine:
                rec.add(rec.diagnostics, mine)

        n.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, stream)
        self._pressure_sub = None
        self._triggers = {c: n.create_client(Trigger, f"{name}/{c}") for c in COMMANDS}
        self._set_client = n.create_client(SetParametersAtomically, f"{name}/set_parameters_atomically")
        self._types_client = n.create_client(GetParameterTypes, f"{name}/get_parameter_types")
        self._get_client = n.create_client(GetParameters, f"{name}/get_parameters")

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        while not self._closed and self.context.ok():
            try:
                self._executor.spin_once(timeout_sec=SPIN_PERIOD)
            except ExternalShutdownException:
                break
            except Exception:  # a callback error must not stop the client; close() ends it
                if self._closed or not self.context.ok():
                    break

    def close(self) -> None:
        """Stop the executor thread, destroy the node, shut the context down (idempotent)."""
        if self._closed:
            return
        self._closed = True
        thread = getattr(self, "_thread", None)
        if thread is not None and thread.is_alive():
            thread.join(timeout=5.0)
        executor = getattr(self, "_executor", None)
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        node = getattr(self, "_node", None)
        if node is not None:
            node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> TwinClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"TwinClient({self.node_name!r}, domain={self.domain}, state={self.state!r})"

    @property
    def domain(self) -> int:
        """The ROS_DOMAIN_ID of this client's context."""
        return self._domain

    # --- waiting ---------------------------------------------------------------------------
    def _wait(self, predicate: Callable[[], Any], timeout: float, what: str) -> Any:
        """``predicate()`` (called under the recorder's lock) once truthy; TwinTimeoutError after ``timeout`` s."""
        if self._closed:
            raise TwinError(f"the client of {self.node_name} is closed")
        end = time.monotonic() + timeout
        with self._rec.cond:
            while True:
                value = predicate()
                if value:
                    return value
                left = end - time.monotonic()
                if left <= 0:
                    raise TwinTimeoutError(what, timeout, self._last_state(), self.node_name)
                self._rec.cond.wait(min(left, SPIN_PERIOD))

    def _last_state(self) -> str | None:
        states = self._rec.states
        return states[-1][1] if states else None

    def _fault_error(self, what: str) -> TwinFaultError:
        """TwinFaultError with the node's reason: the faults status of a /diagnostics sent after
        FAULT was entered (waited for up to FAULT_TEXT_WAIT s; called under the recorder's lock)."""
        entered = self._rec.states[-1][0]
        end = time.monotonic() + FAULT_TEXT_WAIT
        text = "no /diagnostics since (its reason is on /diagnostics, status faults)"
        while True:
            fresh = [d for seq, d in self._rec.diagnostics if seq > entered and "faults" in d]
            if fresh:
                text = fresh[0]["faults"].message
                break
            left = end - time.monotonic()
            if left <= 0:
                break
            self._rec.cond.wait(left)
        return TwinFaultError(f"{self.node_name} went to FAULT while waiting for {what}: {text}")

    def wait_ready(self, timeout: float = 20.0) -> None:
        """Until the node's ``~/state`` has arrived and its command services are there."""

        def ready() -> bool:
            return bool(self._rec.states) and all(c.service_is_ready() for c in self._triggers.values())

        self._wait(ready, timeout, f"the node {self.node_name} (its ~/state and services)")

    @property
    def state(self) -> str | None:
        """The latest state received on ``~/state`` (None before the first)."""
        with self._rec.cond:
            return self._last_state()

    def wait_for_state(self, state: str, timeout: float = 10.0) -> str:
        """Until the node is in ``state``, or has passed through it since the call began.

        TwinFaultError at once if the node goes to FAULT during the wait (unless FAULT is awaited;
        already in FAULT, a wait for another state may end by someone's clear_fault);
        TwinTimeoutError after ``timeout`` s. Returns ``state``.
        """
        if state not in STATES:
            raise ValueError(f"unknown state {state!r}: one of {', '.join(STATES)}")
        with self._rec.cond:
            start = self._rec.states[-1][0] if self._rec.states else 0

        def reached():
            done = state_reached(self._rec.states, state, start)
            if done is None:
                raise self._fault_error(f"state {state}")
            return done

        self._wait(reached, timeout, f"state {state}")
        return state

    def _since_launch(self, kind: list, timeout: float, what: str):
        """The latest entry of ``kind`` received after the current launch began (TwinFaultError on FAULT)."""

        def find():
            mark = self._rec.launch_mark
            if kind and kind[-1][0] > mark:
                return kind[-1]
            states = self._rec.states
            if states and states[-1][1] == events.FAULT and states[-1][0] > mark:
                raise self._fault_error(what)
            return None

        return self._wait(find, timeout, what)[1]

    def launch_speed(self, timeout: float = 10.0) -> float:
        """The launch speed of the current launch (the one under way, else the last), m/s.

        The current launch begins when the twin's ``~/state`` goes to CHARGING or ARMED, whoever
        armed it: this client's ``arm()``, a ground station over MAVLink, another ROS client (and
        at this client's accepted ``arm()``, even before that state arrives). A speed received
        before that is the previous launch's and is not returned. Waits up to ``timeout`` s for
        it; TwinFaultError if the launch ends in FAULT instead.
        """
        return self._since_launch(self._rec.launch_speeds, timeout, "the launch speed (~/launch_speed)")

    def report(self, timeout: float = 30.0) -> dict[str, float | str | None]:
        """The current launch's report: every LaunchResult field (SI; None where NaN, as the CLI's
        JSON; ``outcome`` as its text, e.g. ``settled``).

        The current launch as for ``launch_speed()``: from the latest CHARGING/ARMED on ``~/state``,
        armed by anyone (MAVLink included). Waits up to ``timeout`` s; TwinFaultError on FAULT.
        """
        msg = self._since_launch(self._rec.reports, timeout, "the launch report (~/launch_report)")
        values = {kv.key: kv.value for kv in msg.status[0].values}
        return {name: values[name] if name in TEXT_FIELDS else float_or_none(values[name]) for name in RESULT_FIELDS}

    def prediction(self, timeout: float = 5.0) -> dict[str, Any]:
        """The arm-time prediction (``~/predicted_launch``): its values (floats, ``accepted`` bool)
        and ``message`` ("arm accepted" / "arm refused: <reason>").

        After an ``arm()`` of this client, the prediction that arm made (waited for); else the latest.
        """
        since = self._arm_seq or 0

        def find():
            preds = self._rec.predictions
            return preds[-1] if preds and preds[-1][0] > since else None

        msg = self._wait(find, timeout, "the arm prediction (~/predicted_launch)")[1]
        status = msg.status[0]
        out: dict[str, Any] = {}
        for kv in status.values:
            out[kv.key] = kv.value == "true" if kv.key == "accepted" else float_or_none(kv.value)
        out["message"] = status.message
        return out

    def diagnostics(self, timeout: float = 3.0, fresh: bool = False) -> dict[str, DiagnosticStatus]:
        """The node's latest /diagnostics: status name without the ``<node>: `` prefix -> status.

        ``fresh``: one received after this call (the node sends them at 1 Hz).
        """
        with self._rec.cond:
            since = self._rec.seq if fresh else 0

        def find():
            d = self._rec.diagnostics
            return d[-1] if d and d[-1][0] > since else None

        return self._wait(find, timeout, "/diagnostics from this node")[1]

    def pressure_readings(self, duration: float) -> list[float]:
        """Every ``~/pressure`` reading (Pa absolute) received during the next ``duration`` s.

        Subscribes on first use (the node sends the stream only while someone listens).
        """
        if self._pressure_sub is None:
            from rclpy.qos import QoSProfile
            from sensor_msgs.msg import FluidPressure

            rec = self._rec
            qos = QoSProfile(depth=10, reliability=STREAM.reliability)
            self._pressure_sub = self._node.create_subscription(
                FluidPressure, f"{self.node_name}/pressure", lambda m: rec.add(rec.pressures, m.fluid_pressure), qos
            )
        with self._rec.cond:
            since = self._rec.seq
        time.sleep(duration)
        with self._rec.cond:
            return [p for seq, p in self._rec.pressures if seq > since]

    # --- services ----------------------------------------------------------------------------
    def _call(self, client, request, timeout: float, what: str):
        self._wait(client.service_is_ready, timeout, f"the service {client.srv_name}")
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        end = time.monotonic() + timeout
        while not done.wait(SPIN_PERIOD):
            if future.done():
                break
            if time.monotonic() > end:
                client.remove_pending_request(future)
                raise TwinTimeoutError(what, timeout, self.state, self.node_name)
        return future.result()

    def command(self, name: str, timeout: float | None = None) -> CommandResult:
        """Send a state-machine command (arm, release, abort, reset, clear_fault); the node's answer."""
        from std_srvs.srv import Trigger

        if name not in self._triggers:
            raise ValueError(f"unknown command {name!r}: one of {', '.join(COMMANDS)}")
        timeout = self.call_timeout if timeout is None else timeout
        with self._rec.cond:
            seq = self._rec.seq
        if name == "arm":
            self._arm_seq = seq
        resp = self._call(self._triggers[name], Trigger.Request(), timeout, f"the answer of {self.node_name}/{name}")
        if name == "arm" and resp.success:
            with self._rec.cond:  # the launch begins here, even if ~/state CHARGING arrives later
                self._rec.launch_mark = max(self._rec.launch_mark, seq)
        return CommandResult(bool(resp.success), resp.message)


    # --- parameters -------------------------------------------------------------------------
    def get_params(self, *names: str) -> dict[str, Any]:
        """Current values of the named parameters."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        resp = self._call(self._get_client, GetParameters.Request(names=list(names)), self.call_timeout, "get_parameters")
        return {n: parameter_value_to_python(v) for n, v in zip(names, resp.values, strict=True)}

    def set_params(self, values: Mapping[str, Any] | None = None, /, **kw: Any) -> None:
        """Set parameters atomically (dotted keys: ``set_params({"uav.mass": 80.0})`` or ``**{...}``).

        A whole number given for a floating-point parameter is sent as a float. ParameterRefusedError
        with the node's reason when it refuses (nothing of the set is then applied), an unknown
        key included: the node's answer names it and the nearest key ("did you mean uav.mass?").
        """
        from rcl_interfaces.srv import GetParameterTypes, SetParametersAtomically
        from rclpy.parameter import Parameter

        items = {**(values or {}), **kw}
        if not items:
            return
        names = list(items)

        def types_of(keys: list[str]) -> list[int]:
            request = GetParameterTypes.Request(names=keys)
            return list(self._call(self._types_client, request, self.call_timeout, "get_parameter_types").types)

        types = types_of(names)
        if len(types) != len(names):  # rclpy answers no types at all when one name is not declared
            types = [(types_of([n]) or [None])[0] for n in names]
        # an undeclared name is sent as it is: the node refuses the whole set with its own reason
        # ("uav.mas = 3.0: unknown key; did you mean uav.mass? (not a parameter of this node)")
        params = []
        for (name, value), kind in zip(items.items(), types, strict=True):
            if kind == _TYPE_DOUBLE and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            params.append(Parameter(name, value=value).to_parameter_msg())
        result = self._call(
            self._set_client, SetParametersAtomically.Request(parameters=params), self.call_timeout, "set_parameters_atomically"
        ).result
        if not result.successful:
            raise ParameterRefusedError(result.reason)


"""``RosProbe``: the raw ROS side of the test kit, for what ``TwinClient`` does not cover.

Any topic (recording subscriptions, latched or streamed), any service (``trigger`` and
``call``), parameters on any node (get, set, list), the twin's ``/diagnostics`` loop status,
and the graph through ``node`` (an rclpy node on a Context of its own). Every wait has a
deadline and names what it waited for. Imports rclpy (and the message packages it is handed).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

from . import domains


class RosProbe:
    """An rclpy node in a Context of its own for the test side: any topic, service or parameter.

    Subscriptions record every message with its arrival time, service calls and parameter
    get/set/list on any node, the graph (``node``), all with deadlines and clear failure
    messages (never a bare sleep). ``TwinClient`` is the twin's own interface; this is the raw
    ROS side beside it, for what it does not cover.
    """

    def __init__(self, domain: int, name: str = "catapult_test_client"):
        for key, value in domains.ros_environment(domain).items():
            os.environ[key] = value  # rcl reads the domain and discovery range at init
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.messages: dict[str, list[tuple[float, Any]]] = {}
        self._clients: dict[str, Any] = {}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> RosProbe:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- spinning ----------------------------------------------------------------------
    def spin_for(self, seconds: float) -> None:
        """Process callbacks for ``seconds`` (used to collect a stream, not to wait for a condition)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))

    def wait_for(self, predicate: Callable[[], Any], timeout: float, what: str) -> Any:
        """Spin until ``predicate()`` is truthy; its value. AssertionError naming ``what`` on timeout."""
        end = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.01)

    # --- topics ------------------------------------------------------------------------
    def subscribe(self, topic: str, msg_type, qos=None) -> list[tuple[float, Any]]:
        """Record every message on ``topic`` as (monotonic receive time, msg); returns the list."""
        from rclpy.qos import QoSProfile

        log = self.messages.setdefault(topic, [])
        self.node.create_subscription(
            msg_type, topic, lambda m: log.append((time.monotonic(), m)), qos if qos is not None else QoSProfile(depth=100)
        )
        return log

    def subscribe_latched(self, topic: str, msg_type) -> list[tuple[float, Any]]:
        """As ``subscribe`` with reliable + transient_local (gets the last message on joining)."""
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        return self.subscribe(topic, msg_type, qos)

    def wait_for_message(self, topic: str, predicate: Callable[[Any], bool], timeout: float, what: str = "") -> Any:
        """The first recorded message on ``topic`` with ``predicate(msg)``."""
        log = self.messages[topic]

        def find():
            for _, m in log:
                if predicate(m):
                    return m
            return None

        return self.wait_for(find, timeout, what or f"a matching message on {topic}")

    def loop_status(self, after: float, what: str = "after the launch", timeout: float = 5.0) -> dict[str, str]:
        """The values of the node's ``loop`` status on the latest /diagnostics received after
        ``after`` (monotonic s; subscribe to /diagnostics first), waited for with a deadline."""
        log = self.messages["/diagnostics"]

        def find():
            for t, m in reversed(log):
                if t <= after:
                    return None
                for st in m.status:
                    if st.name.endswith(": loop"):
                        return {kv.key: kv.value for kv in st.values}
            return None

        return self.wait_for(find, timeout, f"a /diagnostics loop status {what}")

    def wait_for_state(self, topic: str, state: str, timeout: float) -> None:
        """Until the last message on the (latched) state topic is ``state``."""
        log = self.messages[topic]
        self.wait_for(
            lambda: log and log[-1][1].data == state,
            timeout,
            f"{topic} == {state} (states seen: {[m.data for _, m in log]})",
        )

    # --- services ----------------------------------------------------------------------
    def _client(self, srv_type, name: str):
        if name not in self._clients:
            self._clients[name] = self.node.create_client(srv_type, name)
        return self._clients[name]

    def wait_for_service(self, name: str, timeout: float = 20.0, srv_type=None) -> None:
        from std_srvs.srv import Trigger

        client = self._client(srv_type or Trigger, name)
        self.wait_for(lambda: client.service_is_ready(), timeout, f"service {name}")

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        client = self._client(srv_type, name)
        self.wait_for(lambda: client.service_is_ready(), timeout, f"service {name}")
        future = client.call_async(request)
        self.wait_for(future.done, timeout, f"the answer of {name}")
        return future.result()

    def trigger(self, name: str, timeout: float = 10.0):
        """Call a std_srvs/Trigger service; the response (success, message)."""
        from std_srvs.srv import Trigger

        return self.call(Trigger, name, Trigger.Request(), timeout)

    # --- parameters --------------------------------------------------------------------
    def set_parameters(self, node: str, values: dict[str, Any], atomically: bool = False):
        """Set parameters of ``node`` (e.g. "/catapult"); the list of SetParametersResult, one per
        parameter (one for an atomic set): a shorter answer is an error here, so that
        ``all(r.successful for r in results)`` can never pass on an empty list."""
        from rcl_interfaces.srv import SetParameters, SetParametersAtomically
        from rclpy.parameter import Parameter

        params = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        if atomically:
            return [self.call(SetParametersAtomically, f"{node}/set_parameters_atomically", SetParametersAtomically.Request(parameters=params)).result]
        results = self.call(SetParameters, f"{node}/set_parameters", SetParameters.Request(parameters=params)).results
        assert len(results) == len(params), f"{node}/set_parameters answered {len(results)} results for {len(params)} parameters"
        return results

    def get_parameters(self, node: str, names: list[str]) -> dict[str, Any]:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        resp = self.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=names))
        return {n: parameter_value_to_python(v) for n, v in zip(names, resp.values, strict=True)}

    def list_parameters(self, node: str) -> list[str]:
        from rcl_interfaces.srv import ListParameters

        return list(self.call(ListParameters, f"{node}/list_parameters", ListParameters.Request()).result.names)


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time -> ns."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec

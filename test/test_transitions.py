"""The ~/transitions topic: every state change, none lost, also to a late subscriber, and in
the launch log (msg_docs/topics.md, log_format.md).

Real node processes on the 250 kg preset (``fault_node``).
"""

from __future__ import annotations

import pytest
from fault_node import NODE, client_logs, node

from catapult_twin.client.ros_probe import RosProbe

ros = pytest.mark.ros

#: (from, to) -> what caused it, written out from msg_docs/state_machine.md's diagram.
CAUSES = {
    ("SAFE", "CHARGING"): "arm", ("CHARGING", "ARMED"): "charged", ("ARMED", "LAUNCHING"): "release",
    ("LAUNCHING", "BRAKING"): "separated", ("BRAKING", "LAUNCHED"): "settled", ("LAUNCHED", "SAFE"): "reset",
    ("CHARGING", "SAFE"): "abort", ("ARMED", "SAFE"): "abort", ("FAULT", "SAFE"): "clear_fault",
}


def transition_values(msgs) -> list[dict[str, str]]:
    out = []
    for m in msgs:
        (st,) = m.status
        out.append({kv.key: kv.value for kv in st.values})
    return out


@ros
def test_transitions_topic_carries_every_change_also_to_a_late_subscriber(ros_domain, tmp_path):
    """Three launches and an abort at time_scale 10 (short CHARGING and ARMED): every change is on
    ~/transitions, in order, each one's from = the previous one's to; a subscriber joining
    afterwards with the documented QoS gets them all."""
    # msg_docs/topics.md: ~/transitions (every change, reliable, transient_local, depth 100)
    from diagnostic_msgs.msg import DiagnosticArray
    from fault_node import launch
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    log_dir = tmp_path / "launches"
    logged = ["-p", "log.enabled:=true", "-p", f"log.directory:={log_dir}"]
    with node(ros_domain, tmp_path, *logged) as proc, RosProbe(ros_domain) as ros:
        logs = client_logs(ros)
        early = ros.subscribe(f"{NODE}/transitions", DiagnosticArray, qos)
        for _ in range(3):
            launch(ros)
            assert ros.trigger(f"{NODE}/reset").success
            ros.wait_for_state(f"{NODE}/state", "SAFE", 10.0)
        assert ros.trigger(f"{NODE}/arm").success
        assert ros.trigger(f"{NODE}/abort").success
        # the abort lands in CHARGING or, a charge being 12 ms of wall time here, in ARMED
        ros.wait_for(lambda: early and transition_values([early[-1][1]])[0]["command"] == "abort", 10.0, "the abort's transition")
        ros.spin_for(0.2)
        got = transition_values([m for _, m in early])
        expected = len(got)
        assert expected in (3 * 6 + 2, 3 * 6 + 3), got
        assert [int(v["sequence"]) for v in got] == list(range(1, expected + 1))
        previous = "SAFE"
        for v in got:
            assert v["from"] == previous, got
            assert CAUSES[(v["from"], v["to"])] == v["command"], v
            previous = v["to"]
        assert previous == "SAFE"
        assert [v["to"] for v in got[:6]] == ["CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED", "SAFE"]
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in early]
        assert stamps == sorted(stamps)
        late: list = []
        ros.node.create_subscription(DiagnosticArray, f"{NODE}/transitions", late.append, qos)
        ros.wait_for(lambda: len(late) >= expected, 10.0, "the late subscriber's history")
        assert transition_values(late) == got
        assert [m.data for _, m in logs["state"]][-1] == "SAFE"
        assert proc.alive(), proc.stderr()
    # the launch log records the topic like any other: each launch file holds its launch's changes
    files = sorted(log_dir.glob("*.mcap"))
    assert len(files) == 4, files
    launch = ["CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED"]
    assert logged_transitions(files[0]) == launch
    # a transient_local topic's history published since the last launch is re-logged at the start of
    # each file (the reset to SAFE), the earlier launch's changes are not (msg_docs/log_format.md: a
    # file holds its own launch's values only)
    assert logged_transitions(files[1]) == ["SAFE", *launch]


def logged_transitions(path) -> list[str]:
    """The ``to`` of every ~/transitions message in a launch file."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from catapult_twin.log.reader import read

    log = read(path)
    (channel,) = [c for c in log.channels.values() if c.topic == "/catapult/transitions"]
    assert channel.type_name == "diagnostic_msgs/msg/DiagnosticArray"
    decoded = [deserialize_message(data, DiagnosticArray) for _, _, cid, data in log.messages if cid == channel.id]
    return [transition_values([m])[0]["to"] for m in decoded]

"""Two nodes with one name: a taken name refuses to start, a later clash is an error.

Real node processes on the 250 kg preset (``fault_node``).
"""

from __future__ import annotations

import time

import pytest
from fault_node import client_logs, node, status, values
from node_process import RosClient

ros = pytest.mark.ros
ERROR = b"\x02"  # the DiagnosticStatus level byte


def name_status(ros: RosClient, predicate, timeout: float, what: str, after: float = 0.0):
    log = ros.messages["/diagnostics"]

    def find():
        for t, m in log:
            st = status(m, ": name")
            if t >= after and st is not None and predicate(st):
                return st
        return None

    return ros.wait_for(find, timeout, what)


@ros
def test_a_taken_name_refuses_to_start_and_a_later_clash_is_an_error(ros_domain, tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    with node(ros_domain, tmp_path / "a") as first, RosClient(ros_domain) as ros:
        client_logs(ros)
        name_status(ros, lambda s: s.level == b"\x00" and values(s)["start_check"] == "done", 20.0, "the first twin's start check done")
        # a second twin under the same name: exit 2, one line naming the clash and the fix
        second = node(ros_domain, tmp_path / "b").start()
        try:
            code = second.wait(timeout=60.0)
        finally:
            second.stop()
        err = second.stderr()
        assert code == 2, err
        assert "Traceback" not in err, err
        assert "sim: error:" in err and "/catapult" in err and "-r __node:=NAME" in err, err
        assert first.alive(), first.stderr()
        ros.spin_for(0.5)  # what the second one published before it left (both name their status "/catapult: name")
        done = lambda s: values(s)["start_check"] == "done"  # noqa: E731  (the first twin's: the second never got there)
        # a node of that name appearing later (here: a plain rclpy node): ERROR while it is there
        imposter = ros.rclpy.create_node("catapult", context=ros.context)
        try:
            t0 = time.monotonic()
            st = name_status(ros, lambda s: s.level == ERROR and done(s), 20.0, "name ERROR with the imposter on the graph", t0)
            assert "name clash" in st.message and "/catapult" in st.message, st.message
            assert values(st)["nodes_with_this_name"] == "2" and int(values(st)["clashes_seen"]) >= 1, values(st)
        finally:
            imposter.destroy_node()
        t1 = time.monotonic()
        st = name_status(ros, lambda s: s.level == b"\x00" and done(s), 20.0, "name OK once the imposter left", t1)
        assert int(values(st)["clashes_seen"]) >= 1, values(st)
        assert first.alive(), first.stderr()

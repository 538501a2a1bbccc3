"""Two nodes with one name: a taken name refuses to start, a later clash is an error.

Real node processes on the 250 kg preset (``fault_node``).
"""

from __future__ import annotations

import time

import pytest
from fault_node import client_logs, node, values, wait_status

from catapult_twin.client.ros_probe import RosProbe

ros = pytest.mark.ros
ERROR = b"\x02"  # the DiagnosticStatus level byte


def name_status(ros: RosProbe, predicate, timeout: float, what: str, after: float = 0.0):
    """The first ': name' status received after ``after`` with ``predicate``."""
    return wait_status(ros, ": name", predicate, timeout, what, after)


def exit_2(twin) -> str:
    """Start ``twin`` (a RawTwinProcess), which must leave by itself with status 2: its stderr."""
    twin.start()
    try:
        code = twin.wait(timeout=60.0)
    finally:
        twin.stop()
    err = twin.stderr()
    assert code == 2, err
    return err


@ros
def test_a_taken_name_refuses_to_start_and_a_later_clash_is_an_error(ros_domain, tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    with node(ros_domain, tmp_path / "a") as first, RosProbe(ros_domain) as ros:
        client_logs(ros)
        name_status(ros, lambda s: s.level == b"\x00" and values(s)["start_check"] == "done", 20.0, "the first twin's start check done")
        # a second twin under the same name: exit 2, one line naming the clash and the fix
        err = exit_2(node(ros_domain, tmp_path / "b"))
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


@ros
def test_a_clash_found_after_the_start_window_sends_the_younger_twin_away(ros_domain, tmp_path):
    """The start window (test-only: 0 s here) shorter than discovery: the newcomer does not see the
    clash in time, yet once it does, the start stamps on ~/_start send it (the younger) away with
    status 2 and one line; the older one runs on, undisturbed."""
    from catapult_twin.node.name_check import WINDOW_ENV

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    with node(ros_domain, tmp_path / "a") as first, RosProbe(ros_domain) as ros:
        client_logs(ros)
        second = node(ros_domain, tmp_path / "b")
        second.env[WINDOW_ENV] = "0"  # test only: no start window, the clash surfaces after it
        err = exit_2(second)
        lines = [line for line in err.splitlines() if line.startswith("sim: error:")]
        assert len(lines) == 1 and "that started earlier is on the ROS graph" in lines[0] and "-r __node:=NAME" in lines[0], err
        assert "Traceback" not in err, err
        assert first.alive(), first.stderr()
        done = lambda s: values(s)["start_check"] == "done"  # noqa: E731
        st = name_status(ros, lambda s: s.level == b"\x00" and done(s), 30.0, "the older twin's name OK once the younger left")
        assert values(st)["nodes_with_this_name"] == "1", values(st)
        assert first.alive(), first.stderr()

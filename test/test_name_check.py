"""One name, one twin (node/name_check.py): who leaves, from counts and start stamps, by hand."""

from __future__ import annotations

from catapult_twin.node.name_check import NameCheck, start_stamp

FQN = "/catapult"


def _pair():
    older = NameCheck(FQN, 7, started=100.0, stamp=start_stamp(1_000, "host", 11))
    younger = NameCheck(FQN, 7, started=100.5, stamp=start_stamp(2_000, "host", 22))
    older.heard(younger.stamp)
    younger.heard(older.stamp)
    older.heard(older.stamp)  # its own, heard on the same topic: ignored
    return older, younger


def test_the_younger_leaves_and_the_older_stays_inside_or_after_the_start_window():
    for now in (100.6, 500.0):  # in both start windows; long after them
        older, younger = _pair()
        older.observe(2, now)
        younger.observe(2, now)
        assert older.refusal is None
        assert younger.refusal is not None and "that started earlier" in younger.refusal and "host:11" in younger.refusal
        assert older.status(now)[0] == 2  # ERROR while both are on the graph


def test_a_tie_is_broken_by_host_and_pid():
    a = NameCheck(FQN, 7, 0.0, start_stamp(5, "host", 1))
    b = NameCheck(FQN, 7, 0.0, start_stamp(5, "host", 2))
    a.heard(b.stamp)
    b.heard(a.stamp)
    a.observe(2, 0.1)
    b.observe(2, 0.1)
    assert (a.refusal is None, b.refusal is None) == (True, False)


def test_a_nameless_clash_in_the_start_window_waits_for_a_stamp_then_takes_this_node_for_the_newcomer():
    check = NameCheck(FQN, 7, started=0.0, stamp=start_stamp(5, "host", 1))
    check.observe(2, 0.5)  # the other's stamp may still be on its way
    assert check.refusal is None
    check.observe(2, 1.4)  # 0.9 s later: still waiting (1 s)
    assert check.refusal is None
    check.observe(2, 1.6)
    assert check.refusal is not None and "is already on the ROS graph" in check.refusal
    late = NameCheck(FQN, 7, started=0.0, stamp=start_stamp(5, "host", 1))
    late.observe(2, 10.0)
    late.observe(2, 12.0)  # after the window, no stamp: an ERROR status, this node stays
    assert late.refusal is None and late.status(12.0)[0] == 2

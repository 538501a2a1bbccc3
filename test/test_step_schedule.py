"""StepSchedule (ROS-free): due steps, catch-up, lost steps, and the stalled wake-ups that the
own lateness leaves out. Expected values are worked out by hand from the schedule's rules."""

from __future__ import annotations

import pytest

from catapult_twin.twin.step_schedule import WAKE_STALL, StepSchedule

MS = 1_000_000  # ns


def run_due(s: StepSchedule, now_ns: int) -> int:
    n = s.due(now_ns)
    for _ in range(n):
        s.ran(now_ns)
    return n


def test_pairs_of_steps_every_2_ms_are_late_by_1_and_0_ms():
    s = StepSchedule(0.001, max_per_tick=20, max_backlog=250)
    s.start(0)
    for wake in range(2, 101, 2):
        assert run_due(s, wake * MS) == 2
    p50, p99 = s.lateness_percentiles()
    assert sorted(set(round(x * 1e3, 9) for x in s.lateness)) == [0.0, 1.0]
    assert p99 == pytest.approx(1e-3)
    assert s.overruns == s.lost_steps == s.wake_stalls == 0
    assert s.lateness_percentiles(own=True) == (p50, p99)


def test_a_stalled_wake_up_is_left_out_of_the_own_lateness_only():
    s = StepSchedule(0.001, max_per_tick=20, max_backlog=250)
    s.start(0)
    for wake in range(2, 41, 2):  # 40 steps on time (late by 1 or 0 ms)
        run_due(s, wake * MS)
    # asked to wake at 42 ms, woke at 142 ms: the 100 steps due from 41 to 140 ms (+2) are late
    s.woke(0.100, 142 * MS)
    assert s.wake_stalls == 1 and s.max_wake_stall == pytest.approx(0.100)
    passes = [run_due(s, 142 * MS) for _ in range(6)]  # catch-up passes at once, 20 steps at most
    assert passes == [20, 20, 20, 20, 20, 2]  # 102 due: five overruns, then on time
    assert s.steps == 142 and s.overruns == 5 and s.lost_steps == 0
    for wake in range(144, 201, 2):  # on time again
        run_due(s, wake * MS)
    _, p99 = s.lateness_percentiles()
    _, own_p99 = s.lateness_percentiles(own=True)
    assert s.max_lateness == pytest.approx(0.101)  # step 41, due at 41 ms, ran at 142 ms
    assert p99 > 0.09  # 102 of 200 steps waited for the stall
    assert own_p99 == pytest.approx(1e-3)  # what is left: the 2 ms pairs
    assert len(s.own_lateness) == 200 - 102


def test_a_wake_up_late_by_less_than_the_threshold_is_no_stall():
    s = StepSchedule(0.001, max_per_tick=20, max_backlog=250)
    s.start(0)
    s.woke(WAKE_STALL * 0.99, 3 * MS)
    run_due(s, 3 * MS)
    assert s.wake_stalls == 0 and len(s.own_lateness) == 3


def test_a_new_launch_forgets_the_stall():
    s = StepSchedule(0.001, max_per_tick=20, max_backlog=250)
    s.start(0)
    s.woke(0.05, 50 * MS)
    s.start(1_000 * MS)
    run_due(s, 1_002 * MS)
    assert len(s.own_lateness) == 2


def test_a_backlog_beyond_max_backlog_is_lost_not_run():
    s = StepSchedule(0.001, max_per_tick=20, max_backlog=250)
    s.start(0)
    assert run_due(s, 400 * MS) == 20  # 400 due: 20 now, 250 kept, 130 given up
    assert s.lost_steps == 130 and s.overruns == 1
    assert s.anchor_ns == 130 * MS  # the twin's time slipped by the lost steps


def test_cpu_billed_inside_sleeps_is_summed_over_wake_ups():
    s = StepSchedule(0.001, max_per_tick=20, max_backlog=250)
    s.start(0)
    s.woke(0.0, 2 * MS, sleep_cpu=40e-6)  # an ordinary wake-up path
    s.woke(0.050, 52 * MS, sleep_cpu=0.030)  # a host freeze billed to the sleeping thread
    s.woke(0.0, 54 * MS)  # no figure given: nothing added
    assert s.sleep_cpu == pytest.approx(0.03004)
    assert s.wake_stalls == 1


def test_the_lateness_window_keeps_the_last_samples_and_their_percentiles_as_numpy():
    import numpy as np

    from catapult_twin.twin.step_schedule import LatenessWindow

    rng = np.random.default_rng(7)
    w = LatenessWindow(size=1000)
    assert len(w) == 0 and all(map(np.isnan, w.percentiles((50.0, 99.0))))
    values = rng.exponential(1e-3, 2537)
    for x in values[:10]:
        w.append(float(x))
    assert list(w) == values[:10].tolist()  # not full yet: what was added, in order
    for x in values[10:]:
        w.append(float(x))
    kept = values[-1000:]  # wrapped twice and a half: the newest 1000, oldest first
    assert len(w) == 1000 and list(w) == kept.tolist()
    for qs in ((50.0, 99.0), (0.0, 100.0), (12.5, 99.9)):
        assert w.percentiles(qs) == pytest.approx(tuple(np.percentile(kept, qs)), rel=1e-12, abs=0)


def test_the_longest_run_of_each_part_is_kept_per_launch():
    from catapult_twin.twin.step_schedule import WORK_PARTS

    s = StepSchedule(0.001, max_per_tick=20, max_backlog=250)
    s.start(0)
    assert s.longest_work == dict.fromkeys(WORK_PARTS, 0.0)
    for part, seconds in (("steps", 0.0004), ("steps", 0.0011), ("steps", 0.0007), ("diagnostics", 0.0025), ("poll", 0.0002)):
        s.worked(part, seconds)
    assert s.longest_work == {"steps": 0.0011, "jobs": 0.0, "poll": 0.0002, "diagnostics": 0.0025}
    with pytest.raises(KeyError):
        s.worked("no_such_part", 1.0)
    s.start(5_000 * MS)  # a new launch: its own longest runs
    assert s.longest_work == dict.fromkeys(WORK_PARTS, 0.0)

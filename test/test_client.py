"""``catapult_twin.client.TwinClient`` against the real node (250 kg preset, fast compressor, time_scale 10).

Expected values come from the offline model (``simulate``) of the same parameters; the node's
refusal texts are the documented ones (msg_docs/services.md, faults.md).
"""

from __future__ import annotations

import threading
import time

import pytest
from fault_node import NODE, PRESET, START_TIMEOUT, node, offline
from shared import SPEED_RTOL_NODE, SPEED_RTOL_PREDICTION, independent_run

from catapult_twin.client import CommandResult, ParameterRefusedError, TwinClient, TwinFaultError, TwinTimeoutError
from catapult_twin.model.results import RESULT_FIELDS

pytestmark = [pytest.mark.ros]



def test_client_drives_a_launch_and_reports_it(ros_domain, tmp_path):
    expected = offline()
    reference = independent_run(str(PRESET))  # the launch speed by test/independent.py
    with (
        node(ros_domain, tmp_path) as proc,
        TwinClient(NODE, domain=ros_domain, localhost=True, connect_timeout=START_TIMEOUT) as twin,
    ):
        assert twin.state == "SAFE"
        refused = twin.release()
        assert isinstance(refused, CommandResult) and not refused and "release is accepted only in ARMED" in refused.message
        armed = twin.arm()
        assert armed.success and armed.message.startswith("arm: SAFE -> CHARGING"), armed.message
        assert twin.wait_for_state("ARMED", timeout=10.0) == "ARMED"
        pred = twin.prediction()
        assert pred["accepted"] is True and pred["message"] == "arm accepted"
        assert pred["launch_speed"] == pytest.approx(reference.launch_speed, rel=SPEED_RTOL_PREDICTION)
        assert twin.release().success
        speed = twin.launch_speed(timeout=10.0)
        assert speed == pytest.approx(reference.launch_speed, rel=SPEED_RTOL_NODE)
        twin.wait_for_state("LAUNCHED", timeout=15.0)
        report = twin.report(timeout=10.0)
        assert set(report) == set(RESULT_FIELDS)
        assert report["launch_speed"] == pytest.approx(speed, rel=1e-12)
        assert report["braking_distance"] == pytest.approx(expected.braking_distance, rel=0.02)
        assert twin.reset().success
        twin.wait_for_state("SAFE", timeout=5.0)
        # a second launch: launch_speed() waits for the new one, not the latched old value
        twin.set_params({"receiver.charge_pressure_gauge": 2.5e6})
        assert twin.arm().success
        with pytest.raises(TwinTimeoutError):
            twin.launch_speed(timeout=0.2)  # ARMED, not released: no launch speed of this launch yet
        twin.wait_for_state("ARMED", timeout=10.0)
        assert twin.release().success
        second = twin.launch_speed(timeout=10.0)
        assert second == pytest.approx(independent_run(str(PRESET), **{"receiver.charge_pressure_gauge": 2.5e6}).launch_speed, rel=SPEED_RTOL_NODE)
        assert second < speed
    assert proc.returncode == 0, proc.stderr()


def test_parameters_timeouts_and_threads(ros_domain, tmp_path):
    with (
        node(ros_domain, tmp_path) as proc,
        TwinClient(NODE, domain=ros_domain, localhost=True, connect_timeout=START_TIMEOUT) as twin,
    ):
        twin.set_params(**{"uav.mass": 240})  # an int for a double parameter is sent as a float
        assert twin.get_params("uav.mass") == {"uav.mass": 240.0}
        with pytest.raises(ParameterRefusedError, match=r"uav\.mass") as refused:
            twin.set_params({"uav.mass": -1.0, "publish_rate": 100.0})
        assert twin.get_params("uav.mass", "publish_rate") == {"uav.mass": 240.0, "publish_rate": 200.0}, (
            "atomic: nothing applied"
        )
        assert "-1.0" in str(refused.value)
        with pytest.raises(ParameterRefusedError, match=r"uav\.masss"):
            twin.set_params({"uav.masss": 1.0})
        # a timeout names what was awaited, for how long, and the last state seen
        start = time.monotonic()
        with pytest.raises(TwinTimeoutError) as timeout:
            twin.wait_for_state("ARMED", timeout=0.3)
        assert time.monotonic() - start >= 0.3
        text = str(timeout.value)
        assert "state ARMED" in text and "0.3 s" in text and "last state seen: SAFE" in text, text
        assert timeout.value.last_state == "SAFE" and timeout.value.timeout == 0.3
        with pytest.raises(ValueError, match="unknown state"):
            twin.wait_for_state("READY", timeout=1.0)
        # many threads at once: every call answered, no crossed answers
        errors: list[BaseException] = []
        answers: list[str] = []

        def worker() -> None:
            try:
                for _ in range(5):
                    answers.append(twin.reset().message)
                    assert twin.get_params("uav.mass")["uav.mass"] == 240.0
                    assert twin.state == "SAFE"
            except BaseException as exc:  # collected for the assert below
                errors.append(exc)

        threads = [threading.Thread(target=worker) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60.0)
        assert not errors, errors
        assert len(answers) == 20 and all("reset" in a and "only in LAUNCHED" in a for a in answers), answers[:3]
    assert proc.returncode == 0, proc.stderr()


def test_fault_injection_and_diagnostics(ros_domain, tmp_path):
    with (
        node(ros_domain, tmp_path) as proc,
        TwinClient(NODE, domain=ros_domain, localhost=True, connect_timeout=START_TIMEOUT) as twin,
    ):
        twin.inject_fault("lock_release_fails", True)
        faults = twin.diagnostics(timeout=5.0, fresh=True)["faults"]
        assert faults.level == 1 and "trolley locks fail to release" in faults.message, faults
        assert twin.arm().success
        twin.wait_for_state("ARMED", timeout=10.0)
        assert twin.release().success, "release is accepted; the locks then hold"
        with pytest.raises(TwinFaultError, match="lock_release_fails"):
            twin.launch_speed(timeout=10.0)  # the launch ends in FAULT: no speed, said at once
        assert twin.state == "FAULT"
        with pytest.raises(TwinTimeoutError, match="last state seen: FAULT"):
            twin.wait_for_state("LAUNCHED", timeout=0.5)  # already in FAULT: only a timeout ends it
        diag = twin.diagnostics(timeout=5.0, fresh=True)
        assert diag["faults"].values["cause"] == "fault.lock_release_fails"
        assert diag["state"].message == "FAULT" and diag["state"].level == 2
        refused = twin.clear_fault()
        assert not refused.success and "the cause is still present (fault.lock_release_fails = True)" in refused.message
        twin.inject_fault("fault.lock_release_fails", False)
        assert twin.clear_fault().success
        twin.wait_for_state("SAFE", timeout=5.0)
    assert proc.returncode == 0, proc.stderr()


def test_no_node_times_out_naming_it_and_closes(ros_domain):
    before = threading.active_count()
    with pytest.raises(TwinTimeoutError, match=r"the node /nobody .*last state seen: none"):
        TwinClient("/nobody", domain=ros_domain, localhost=True, connect_timeout=0.5)
    assert threading.active_count() == before, "the executor thread was left running"
    twin = TwinClient("nobody", domain=ros_domain, localhost=True, connect_timeout=None)
    assert twin.node_name == "/nobody" and twin.domain == ros_domain and twin.state is None
    twin.close()
    twin.close()  # idempotent
    assert not twin.context.ok()
    with pytest.raises(Exception, match="closed"):
        twin.wait_for_state("SAFE", 1.0)

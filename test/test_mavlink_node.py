"""End to end: the real node process with its MAVLink link, the kit's ground station, rclpy.

A bounded fuzz hits the node's MAVLink port first; then a full launch is commanded over
MAVLink (ARM_DISARM 1, NAV_TAKEOFF) and LAUNCH_SPD must equal, as float32, what the node
publishes on ``~/launch_speed``. A node in a namespace names the plug-ins' /diagnostics
statuses as the core does, and says MAV_STATE_POWEROFF when stopped. The node runs as the
kit's ``TwinProcess`` (a private domain, DDS on this host), driven by ``TwinClient`` and
``GroundStation`` as a ground-station team would.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import free_udp_port
from mavlink_rig import fuzz_datagrams
from pymavlink.dialects.v20 import common as mav2

import catapult_twin.node.main  # noqa: F401  (the node's entry point: a broken node fails here, never a skip)
from catapult_twin.client.gcs import GroundStation, StatusText
from catapult_twin.client.process import TwinProcess

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.process]

#: Fast compressor so CHARGING takes a fraction of a second (compressor.free_air_flow, m^3/s of free air).
FAST_COMPRESSOR = 10.0
START_TIMEOUT = 30.0  # s: node start + discovery on a loaded 2-core machine


@pytest.fixture
def rig(tmp_path):
    port = free_udp_port()
    gcs = GroundStation(f"udpin:127.0.0.1:{port}")
    proc = TwinProcess(
        {"compressor.free_air_flow": FAST_COMPRESSOR},
        mavlink_url=f"udpout:127.0.0.1:{port}",
        log_dir=tmp_path / "launches",  # the MCAP log of this launch stays in the test's dir
        work_dir=tmp_path / "twin",
    )
    try:
        proc.start()
        client = proc.connect(timeout=START_TIMEOUT)
        try:
            yield proc, client, gcs
            assert proc.alive(), f"the node died: {proc.stderr_tail()}"
        finally:
            client.close()
    finally:
        proc.stop()
        gcs.close()
    assert proc.returncode == 0 and not proc.problems(), proc.problems() or proc.stderr_tail()


def test_launch_commanded_over_mavlink_matches_launch_speed_topic(rig):
    proc, client, gcs = rig
    gcs.wait_for_twin(timeout=30.0)

    # Bounded fuzz at the node's port (the GCS sends back to the node's source address).
    for d in fuzz_datagrams(seed=7, n=400):
        gcs.raw(d)
    gcs.wait_for("HEARTBEAT", timeout=20.0, since=gcs.mark())
    gcs.wait_for("HEARTBEAT", timeout=20.0)  # the next one: two heartbeats after the fuzz
    assert proc.alive()

    # msg_docs STATUSTEXT: an injected fault switched on, and at each arm while it is on: CRITICAL. A sensor
    # fault changes only ~/pressure, so the launch below stays the same (msg_docs/faults.md).
    client.inject_fault("pressure_sensor", "noisy")
    injected = "Fault fault.pressure_sensor: injected: pressure sensor noisy"
    assert gcs.wait_for_statustext(injected, timeout=20.0) == StatusText(mav2.MAV_SEVERITY_CRITICAL, injected)

    assert gcs.arm() == mav2.MAV_RESULT_ACCEPTED, gcs.statustexts()
    # CHARGING first (not armed yet), then ARMED: custom_mode 2 with the armed flag.
    armed = gcs.wait_for("HEARTBEAT", lambda m: m.custom_mode == 2, timeout=60.0)
    assert armed.base_mode & mav2.MAV_MODE_FLAG_SAFETY_ARMED
    active = "Fault fault.pressure_sensor: active: pressure sensor noisy"
    assert gcs.wait_for_statustext(active, timeout=20.0).severity == mav2.MAV_SEVERITY_CRITICAL

    assert gcs.takeoff() == mav2.MAV_RESULT_ACCEPTED
    value = gcs.wait_for("NAMED_VALUE_FLOAT", timeout=20.0)
    launch_speed = client.launch_speed(timeout=20.0)
    assert value.name == "LAUNCH_SPD"
    assert np.float32(value.value) == np.float32(launch_speed)
    assert gcs.launch_speed(timeout=1.0) == value.value
    text = f"Launch: takeoff {launch_speed:.2f} m/s, peak "
    # Sent right after LAUNCH_SPD, then EXTENDED_SYS_STATE IN_AIR: wait for them, they may still be in flight.
    gcs.wait_for_statustext(text, timeout=20.0)
    assert all(t.severity == mav2.MAV_SEVERITY_NOTICE for t in gcs.statustexts() if t.text.startswith(text))
    gcs.wait_for("EXTENDED_SYS_STATE", lambda m: m.landed_state == mav2.MAV_LANDED_STATE_IN_AIR, timeout=20.0)
    seq = [m.landed_state for m in gcs.messages("EXTENDED_SYS_STATE")]
    changes = [s for i, s in enumerate(seq) if i == 0 or s != seq[i - 1]]
    assert changes == [mav2.MAV_LANDED_STATE_ON_GROUND, mav2.MAV_LANDED_STATE_TAKEOFF, mav2.MAV_LANDED_STATE_IN_AIR]
    # A second arm while launched is refused by the node's state machine, over MAVLink, with the reason.
    before = gcs.mark()
    assert gcs.arm() in (mav2.MAV_RESULT_DENIED, mav2.MAV_RESULT_TEMPORARILY_REJECTED)
    gcs.wait_for_statustext("refused", timeout=20.0, since=before)


def test_plugin_statuses_use_the_full_node_name_and_poweroff_at_shutdown(tmp_path):
    """Named by the full node name: in namespace /pad7 the core writes "/pad7/catapult: state"; the MAVLink link and the
    launch log must name theirs the same way (they wrote "catapult: ..."). msg_docs HEARTBEAT: one with
    MAV_STATE_POWEROFF (7 in common.xml) when the node is stopped (SIGINT), and the node exits 0."""
    port = free_udp_port()
    proc = TwinProcess(namespace="/pad7", mavlink_url=f"udpout:127.0.0.1:{port}", log_dir=tmp_path, work_dir=tmp_path / "twin")
    assert proc.node_name == "/pad7/catapult"
    with GroundStation(f"udpin:127.0.0.1:{port}") as gcs:
        try:
            proc.start()
            client = proc.connect(timeout=START_TIMEOUT)
            try:
                want = {"state", "mavlink", "launch log"}  # the client keeps the statuses named "/pad7/catapult: ..."
                for _ in range(30):  # /diagnostics at 1 Hz: up to ~30 s for all three
                    if want <= set(client.diagnostics(timeout=5.0, fresh=True)):
                        break
                assert want <= set(client.diagnostics(timeout=5.0)), f"statuses {sorted(want)} named /pad7/catapult: ..."
                gcs.wait_for_twin(timeout=20.0)
            finally:
                client.close()
        finally:
            assert proc.stop() == 0, proc.stderr_tail()
        gcs.wait_for("HEARTBEAT", lambda m: m.system_status == 7, timeout=10.0)
        last = gcs.heartbeats()[-1]
        assert last.system_status == 7 and last.custom_mode == 0  # SAFE, the last word
    assert not proc.problems(), proc.problems()

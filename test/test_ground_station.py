"""The kit's ``GroundStation`` against a real twin (``TwinProcess``, MAVLink on 127.0.0.1, instant
charge, time_scale 4), and ``TwinClient`` where a MAVLink ground station arms.

Expected numbers come from the offline model of the node's default parameters (the 50 kg preset,
``config.load()``) at the node's fixed step; MAVLink behaviour from msg_docs/mavlink.md: the
launch speed as NAMED_VALUE_FLOAT ``LAUNCH_SPD`` (float32 of ``~/launch_speed``), the takeoff
STATUSTEXT ``Launch: takeoff <v:.2f> m/s, ...``, refusals as STATUSTEXT (chunked beyond 50
characters), signing with SHA-256 of the key file's passphrase, unsigned and wrongly signed
frames dropped by the twin and counted in its diagnostics.
"""

from __future__ import annotations

import hashlib
import re
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import free_udp_port
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameterTypes

from catapult_twin.client import ParameterRefusedError, TwinTimeoutError
from catapult_twin.client.gcs import GroundStation, MavlinkError, StatusText
from catapult_twin.client.process import TwinProcess, _float_keys
from catapult_twin.model import config, simulate
from catapult_twin.plugin_api.observers import load_plugins
from catapult_twin.twin.keys import known_keys

pytestmark = [pytest.mark.ros, pytest.mark.process, pytest.mark.slow]

START_TIMEOUT = 30.0  # s: node start + discovery on a loaded 2-core machine
LAUNCH_SPEED_TOL = 0.005  # relative, as test_client
#: MAV_RESULT (MAVLink common.xml), written out rather than read from the encoder under test.
ACCEPTED, DENIED = 0, 2
#: MAV_SEVERITY NOTICE and WARNING (MAVLink common.xml).
NOTICE, WARNING = 5, 4
PASSPHRASE = b"catapult test passphrase"


def expected_speed() -> float:
    """The node's default launch (config.load(): the 50 kg preset) run offline at its fixed step, m/s."""
    params = config.load()
    return simulate(params, dt=params.solver.dt, series=False).result.launch_speed


@pytest.fixture
def twin_link(tmp_path):
    """(a client of a twin sending MAVLink to a free UDP port with signing on, the ground station's URL, the key file)."""
    key_file = tmp_path / "gcs.key"
    key_file.write_bytes(PASSPHRASE + b"\n")
    port = free_udp_port()
    proc = TwinProcess(
        {"mavlink.signing_key_file": str(key_file)},
        mavlink_url=f"udpout:127.0.0.1:{port}", time_scale=4.0, charge="instant", work_dir=tmp_path / "twin",
    )  # fmt: skip
    proc.start()
    try:
        client = proc.connect(timeout=START_TIMEOUT)
        try:
            yield client, f"udpin:127.0.0.1:{port}", key_file
        finally:
            client.close()
    finally:
        proc.stop()
    assert proc.returncode == 0 and not proc.problems(), proc.problems() or proc.stderr_tail()


def mavlink_status(client, key: str, at_least: int, timeout: float = 20.0) -> int:
    """The twin's mavlink diagnostics value ``key`` once it reaches ``at_least`` (/diagnostics at 1 Hz; bounded)."""
    deadline = time.monotonic() + timeout
    seen = None
    while time.monotonic() < deadline:
        try:
            seen = int(client.diagnostics(timeout=5.0, fresh=True)["mavlink"].values[key])
        except TwinTimeoutError:  # a loaded host delays one; the deadline still holds
            continue
        if seen >= at_least:
            return seen
    raise AssertionError(f"the twin's mavlink diagnostics {key} stayed at {seen} for {timeout:g} s, expected >= {at_least}")


def test_signed_launch_over_mavlink_with_launch_speed_and_statustext(twin_link):
    client, url, key_file = twin_link
    speed = expected_speed()
    # the key as bytes (SHA-256 of the passphrase, msg_docs/mavlink.md "Signing"), not the file
    with GroundStation(url, key=hashlib.sha256(PASSPHRASE).digest()) as gcs:
        assert gcs.wait_for_twin(timeout=10.0) == (1, 1)
        before = gcs.mark()
        assert gcs.takeoff() == DENIED  # release refused in SAFE: its reason comes as STATUSTEXT
        refusal = gcs.wait_for_statustext("release is accepted only in ARMED", timeout=5.0, since=before)
        assert refusal.severity == WARNING and len(refusal.text) > 50, refusal
        chunks = [m for m in gcs.messages("STATUSTEXT", since=before) if m.id != 0]
        assert len(chunks) >= 2 and "".join(m.text for m in chunks).startswith(refusal.text), chunks
        assert gcs.arm() == ACCEPTED
        client.wait_for_state("ARMED", timeout=10.0)
        assert gcs.takeoff() == ACCEPTED
        got = gcs.launch_speed(timeout=15.0)
        assert got == pytest.approx(speed, rel=LAUNCH_SPEED_TOL)
        ros_speed = client.launch_speed(timeout=10.0)  # a MAVLink arm counts as the client's current launch
        assert got == float(np.float32(ros_speed)), (got, ros_speed)
        text = gcs.wait_for_statustext("Launch: takeoff", timeout=5.0)
        assert text.severity == NOTICE and text.text.startswith(f"Launch: takeoff {ros_speed:.2f} m/s"), text
        assert isinstance(text, StatusText)
        # every frame heard was signed with our key; the twin rejected none of ours
        assert gcs.messages() and all(m.get_signed() for m in gcs.messages()), "an unsigned frame got through"
        assert gcs.signature_rejected == 0
        # each message came stamped: kernel receive time (UDP) no later than the parse time
        arrivals = gcs.arrivals("NAMED_VALUE_FLOAT")
        assert arrivals and all(a.kernel_ns is not None and a.kernel_ns <= a.wall_ns for a in arrivals)
        assert [b.custom_mode for b in gcs.heartbeats()][:1] == [0]  # SAFE first (custom_mode 0)
        client.wait_for_state("LAUNCHED", timeout=15.0)
        gcs.wait_for("HEARTBEAT", lambda m: m.custom_mode == 5, timeout=3.0)  # LAUNCHED: custom_mode 5
        assert gcs.twin_state == "LAUNCHED"
    # a second launch, armed over MAVLink with the key file as the twin reads it: for the ROS
    # client it is the current launch, so the first launch's latched speed is not handed back
    assert client.reset().success
    client.wait_for_state("SAFE", timeout=5.0)
    with GroundStation(url, key=key_file) as gcs:
        gcs.wait_for_twin(timeout=10.0)
        assert gcs.arm() == ACCEPTED
        client.wait_for_state("ARMED", timeout=10.0)
        with pytest.raises(TwinTimeoutError, match="launch speed"):
            client.launch_speed(timeout=0.5)
        with pytest.raises(TwinTimeoutError, match="launch report"):
            client.report(timeout=0.2)
        with pytest.raises(MavlinkError, match="LAUNCH_SPD of the current launch"):
            gcs.launch_speed(timeout=0.5)
        assert gcs.takeoff() == ACCEPTED
        assert client.launch_speed(timeout=15.0) == pytest.approx(speed, rel=LAUNCH_SPEED_TOL)
        assert client.report(timeout=20.0)["outcome"] == "settled"


def test_a_wrong_key_or_none_is_ignored_by_the_twin(twin_link):
    client, url, _ = twin_link
    with GroundStation(url, key=hashlib.sha256(b"not the passphrase").digest()) as gcs:
        with pytest.raises(MavlinkError, match=r"no vehicle HEARTBEAT on udpin:127\.0\.0\.1:\d+ within 3 s"):
            gcs.wait_for_twin(timeout=3.0)  # the twin's frames fail our check ...
        assert gcs.signature_rejected > 0 and not gcs.messages()
        gcs.target = (1, 1)
        with pytest.raises(MavlinkError, match="no COMMAND_ACK for command 400"):
            gcs.arm(timeout=2.0)  # ... and ours fail the twin's: no arm
        assert mavlink_status(client, "signing_rejected_bad_signature", 1) >= 1
    assert client.state == "SAFE"
    with GroundStation(url) as gcs:  # unsigned: hears the twin (no key to check with), is not heard
        gcs.wait_for_twin(timeout=10.0)
        with pytest.raises(MavlinkError, match="no COMMAND_ACK for command 400"):
            gcs.arm(timeout=2.0)
        assert mavlink_status(client, "signing_rejected_unsigned", 1) >= 1
        assert gcs.mav.signing.sig_count > 0, "the twin's frames are signed"
    assert client.state == "SAFE"


def test_set_params_passes_the_nodes_unknown_key_reason(tmp_path):
    with TwinProcess(time_scale=4.0, charge="instant", work_dir=tmp_path) as proc:
        client = proc.connect(timeout=START_TIMEOUT)
        try:
            with pytest.raises(ParameterRefusedError) as refused:
                client.set_params({"uav.mas": 3.0, "uav.mass": 40})
            text = str(refused.value)
            assert "uav.mas" in text and "did you mean uav.mass?" in text and "not a parameter of this node" in text, text
            assert client.get_params("uav.mass") == {"uav.mass": config.load().uav.mass}, "atomic: nothing applied"
            # TwinProcess's double keys (from the twin's tables) are the ones the node declares double
            specs = {spec.name: spec for module in load_plugins() for spec in module.PARAMETERS}
            names = known_keys(specs)
            request = GetParameterTypes.Request(names=names)
            types = client._call(client._types_client, request, 10.0, "get_parameter_types").types
            assert len(types) == len(names), "every key of the twin's tables is declared"
            assert {n for n, t in zip(names, types, strict=True) if t == ParameterType.PARAMETER_DOUBLE} == _float_keys()
        finally:
            client.close()


def test_the_signed_launch_example_of_docs_testing_md_passes(tmp_path):
    from test_pytest_plugin import run_pytest

    page = (Path(__file__).resolve().parents[1] / "docs" / "testing.md").read_text()
    source = next(b for b in re.findall(r"```python\n(.*?)```", page, re.S) if "def test_a_signed_launch" in b)
    run = run_pytest(tmp_path, source.replace("14552", str(free_udp_port())))  # the page's port, swapped for a free one
    assert run.returncode == 0 and "1 passed" in run.stdout, run.stdout[-6000:] + run.stderr[-3000:]

"""The node's start and stop as a user meets them: the start values it
refuses, each in one line with status 2, the standard ROS parameters it takes, the refusal of
unknown names at run time, and a quiet exit on SIGINT mid-launch.

Expected messages are written out here from the documented ranges (msg_docs/parameters.md),
not taken from the node's code.
"""

from __future__ import annotations

import re
import signal
import subprocess

import pytest
from conftest import free_udp_port
from shared import FAST_FLOW, QUIET, START_TIMEOUT, start_client

from catapult_twin.client.process import RawTwinProcess
from catapult_twin.client.ros_probe import RosProbe
from catapult_twin.model import config
from catapult_twin.plugin_api.observers import load_plugins
from catapult_twin.twin.faults import FAULT_KEYS
from catapult_twin.twin.keys import NODE_KEYS

pytestmark = [pytest.mark.ros]

#: Every parameter this node declares itself (the names of msg_docs/parameters.md's tables).
NODE_PARAMETERS = {
    *config.SCHEMA,
    *(k.name for k in NODE_KEYS),
    *(fk.name for fk in FAULT_KEYS),
    *(spec.name for module in load_plugins() for spec in module.PARAMETERS),
}


def refused_start(domain: int, ros_args: list[str]) -> str:
    """Start the node with ``ros_args``; it must end by itself with status 2 and one line on
    stderr, no traceback. Returns that line."""
    twin = RawTwinProcess(domain, [*ros_args, *QUIET]).start()
    try:
        status = twin.wait(timeout=START_TIMEOUT)
    except subprocess.TimeoutExpired:
        twin.stop()
        raise AssertionError(f"the node started with {ros_args} (it should refuse them):\n{twin.stdout()[-2000:]}") from None
    err = twin.stderr()
    twin.stop()
    assert status == 2, f"exit status {status}\n{err}"
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    return lines[0]


def params_file(tmp_path, text: str) -> str:
    path = tmp_path / "my.params.yaml"
    path.write_text(text)
    return str(path)


# --- item 13: unknown keys ---------------------------------------------------------------
def test_unknown_parameter_on_the_command_line_is_refused(ros_domain):
    line = refused_start(ros_domain, ["-p", "no_such.key:=1.0"])
    assert line.startswith("sim: error: no_such.key = 1.0: unknown key"), line
    nearest = re.search(r"nearest is (\S+)", line)
    assert nearest and nearest.group(1) in NODE_PARAMETERS, f"no known key named as the nearest: {line}"


def test_typo_in_a_wildcard_params_file_names_the_key_meant(ros_domain, tmp_path):
    path = params_file(tmp_path, "/**:\n  ros__parameters:\n    uav:\n      mas: 60.0\n")
    line = refused_start(ros_domain, ["--params-file", path])
    assert "uav.mas = 60.0: unknown key; did you mean uav.mass?" in line, line


def test_typo_in_a_params_file_for_the_node_by_name_is_refused(ros_domain, tmp_path):
    path = params_file(tmp_path, "catapult:\n  ros__parameters:\n    publish_rat: 100.0\n")
    line = refused_start(ros_domain, ["--params-file", path])
    assert "publish_rat = 100.0: unknown key; did you mean publish_rate?" in line, line


def test_standard_ros_parameters_are_taken_and_unknown_sets_refused(ros_domain, tmp_path):
    """use_sim_time, start_type_description_service and qos_overrides.* are ROS's own: the node
    starts with them (from -p and from a /** file); an int for a float key is taken as the float.
    At run time a set of an unknown name is refused naming the nearest key, alone or atomically."""
    path = params_file(tmp_path, "/**:\n  ros__parameters:\n    use_sim_time: false\n")
    args = [
        "--params-file", path,
        "-p", "start_type_description_service:=true",
        "-p", "qos_overrides./catapult/state.publisher.depth:=5",
        "-p", "uav.mass:=60",
        "-p", FAST_FLOW, *QUIET,
    ]
    with RawTwinProcess(ros_domain, args) as twin, RosProbe(ros_domain) as ros:
        start_client(ros)
        assert twin.alive()
        got = ros.get_parameters("/catapult", ["uav.mass"])["uav.mass"]
        assert isinstance(got, float) and got == 60.0, got
        (result,) = ros.set_parameters("/catapult", {"uav.mas": 55.0})
        assert not result.successful
        assert "uav.mas: unknown key; did you mean uav.mass?" in result.reason, result.reason
        (result,) = ros.set_parameters("/catapult", {"publish_rate": 100.0, "publsh_rate": 100.0}, atomically=True)
        assert not result.successful
        assert "publsh_rate: unknown key; did you mean publish_rate?" in result.reason, result.reason
        assert ros.get_parameters("/catapult", ["publish_rate"])["publish_rate"] == 200.0, "half of the atomic set applied"


# --- item 14: bad values ------------------------------------------------------------------
@pytest.mark.parametrize(
    ("arg", "message"),
    [
        ("uav.mass:=-1.0", "uav.mass = -1.0: out of range, allowed (0, 10000] kg"),
        ("publish_rate:=0.5", "publish_rate = 0.5: out of range, allowed [1, 1000] Hz"),
        ("mavlink.system_id:=300", "mavlink.system_id = 300: out of range, allowed [1, 255]"),
        ("fault.pressure_sensor:=broken", "fault.pressure_sensor = 'broken': must be one of ok | dropout | stuck | noisy"),
        ("uav.mass:=heavy", "uav.mass = 'heavy': must be a number in (0, 10000] kg"),
    ],
)
def test_bad_value_at_start_is_the_cli_line(ros_domain, arg, message):
    line = refused_start(ros_domain, ["-p", arg])
    assert line == f"sim: error: {message}", line


# --- item 16: a quiet exit ----------------------------------------------------------------
@pytest.mark.parametrize("plugins", [False, True], ids=["alone", "plugins"])
def test_sigint_mid_launch_exits_quietly(ros_domain, tmp_path, plugins):
    """SIGINT while BRAKING: status 0, and stderr holds no traceback and no rosout failure (the
    node's last words are logged while its context is still valid)."""
    if plugins:
        extra = ["-p", f"log.directory:={tmp_path}", "-p", f"mavlink.url:=udpout:127.0.0.1:{free_udp_port()}"]
    else:
        extra = QUIET
    twin = RawTwinProcess(ros_domain, ["-p", FAST_FLOW, "-p", "time_scale:=1.0", *extra]).start()
    try:
        with RosProbe(ros_domain) as ros:
            start_client(ros)
            assert ros.trigger("/catapult/arm").success
            ros.wait_for_state("/catapult/state", "ARMED", 20.0)
            assert ros.trigger("/catapult/release").success
            ros.wait_for_state("/catapult/state", "BRAKING", 10.0)  # mid-launch
        status = twin.stop(signal.SIGINT, timeout=15.0)
    finally:
        if twin.alive():
            twin.stop(signal.SIGKILL)
    err = twin.stderr()
    assert status == 0, f"exit status {status}\n{err}"
    assert "Traceback" not in err, err
    assert "rosout" not in err and "context is invalid" not in err, err

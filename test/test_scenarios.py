"""Scenario files: the shipped ones hold on the real twin and agree with the offline model;
``catapult-twin scenario`` exits 0 / 1 / 2 and writes JUnit XML.

Every number a scenario expects is recomputed here with ``catapult_twin.model.simulate`` from
the parameters its steps set (never taken from the twin). The shipped scenarios run one after
the other on one twin (time_scale 10, instant charge; each sets what it needs and ends in SAFE);
the command line is run as a subprocess for its exit status, output and JUnit file.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from catapult_twin.client.gcs import gcs_url_for
from catapult_twin.client.process import TwinProcess
from catapult_twin.client.scenario import free_udp_port, run_scenario
from catapult_twin.client.scenario_file import ScenarioFileError, load, parse
from catapult_twin.model import config, simulate

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((REPO / "scenarios").glob("*.yaml"))
#: What the shipped set must cover (file stem -> the case, as docs/testing.md lists them).
REQUIRED = {
    "nominal_launch": "a nominal launch",
    "arm_refused_over_g": "arm refused for over-g",
    "abort_during_charge": "abort during the charge",
    "lock_release_fails": "lock release fails",
    "leak": "a leak",
    "pressure_sensor_dropout": "pressure-sensor dropout",
    "cable_break": "cable break",
    "uav_hang_up": "UAV hang-up",
}


@functools.cache
def _model(params: tuple):
    """The offline LaunchResult of the default preset with ``params`` (sorted items), once each."""
    return simulate(config.load(overrides=dict(params)), series=False).result


def model_expectations(path: Path):
    """(step label, quantity, [expected, tol] from the file, the offline model's value) for every
    numeric expectation of a launch quantity, from the physics keys its steps set so far."""
    sc = load(path)
    overrides = {k: v for k, v in sc.start.params.items() if k in config.SCHEMA}
    fault_gap = 0.0
    for step in sc.steps:
        if step.kind in ("set", "fault"):
            for key, value in step.args["values"].items():
                if key in config.SCHEMA:
                    overrides[key] = value
                elif key == "fault.piston_gap":  # the launch uses max(cylinder.piston_gap, fault.piston_gap)
                    fault_gap = value
        if step.kind != "expect":
            continue
        a = step.args
        params = {**overrides, "cylinder.piston_gap": max(overrides.get("cylinder.piston_gap", 0.0), fault_gap)}
        if a["what"] == "launch_speed" and a["expected"] is not None:
            checks = {"launch_speed": a["expected"]}
        elif a["what"] in ("report", "prediction"):
            checks = {k: v for k, v in a["checks"].items() if isinstance(v, tuple)}
        else:
            continue
        result = _model(tuple(sorted(params.items())))
        for key, expected in checks.items():
            yield step.label(), key, expected, getattr(result, key)


def test_shipped_scenarios_cover_the_issue():
    stems = {p.stem for p in SCENARIOS}
    assert set(REQUIRED) <= stems, f"missing: {[REQUIRED[s] for s in set(REQUIRED) - stems]}"
    for path in SCENARIOS:
        load(path)  # well-formed


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_numbers_agree_with_the_offline_model(path):
    found = list(model_expectations(path))
    for label, key, (value, tol), model in found:
        # half the tolerance for the file's rounding; the other half is the twin's
        assert abs(value - model) <= tol / 2, f"{path.name} {label}: {key} {value} ± {tol}, the model says {model:.6g}"
    if path.stem in ("nominal_launch", "leak", "pressure_sensor_dropout", "mavlink_launch"):
        assert any(k == "launch_speed" for _, k, _, _ in found), f"{path.name} checks no launch speed"


@pytest.fixture(scope="module")
def shared_twin(tmp_path_factory):
    """One twin for all the shipped scenarios (time_scale 10, instant charge, MAVLink to us)."""
    port = free_udp_port()
    proc = TwinProcess(
        mavlink_url=f"udpout:127.0.0.1:{port}", time_scale=10.0, charge="instant", work_dir=tmp_path_factory.mktemp("twin")
    )
    proc.start()
    try:
        client = proc.connect(30.0)
    except BaseException:
        proc.stop()
        raise
    yield client
    client.close()
    proc.stop()
    assert not proc.problems(), proc.problems()


def _back_to_safe(twin) -> None:
    """After a failed scenario: faults off, the twin in SAFE, so the next one starts clean."""
    twin.set_params({"fault.lock_release_fails": False, "fault.cable_break_at": 0.0, "fault.uav_hang_up": False,
                     "fault.piston_gap": 0.0, "fault.pressure_sensor": "ok"})  # fmt: skip
    for command in ("abort", "reset", "clear_fault"):
        twin.command(command)
    twin.wait_for_state("SAFE", 20.0)
    twin.set_params({"uav.max_accel_g": 10.0})


@pytest.mark.ros
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenario_holds_on_the_twin(path, shared_twin):
    outcome = run_scenario(load(path), client=shared_twin, gcs_url=gcs_url_for(shared_twin.process.mavlink_url))
    if not outcome.passed:
        _back_to_safe(shared_twin)
    assert outcome.passed, f"{outcome.status}: {outcome.message}\n" + "\n".join(outcome.log) + outcome.detail
    assert len(outcome.log) == len(load(path).steps)
    assert shared_twin.state == "SAFE", f"{path.name} must leave the twin SAFE for the next one"


def cli(*args: str, env: dict | None = None, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "catapult_twin", "scenario", *args],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.mark.ros
def test_cli_attach_passes_and_writes_junit(shared_twin, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(shared_twin.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_LOCALHOST_ONLY", None)
    out = tmp_path / "reports" / "scenarios.xml"
    gcs = gcs_url_for(shared_twin.process.mavlink_url)
    files = [str(REPO / "scenarios" / "nominal_launch.yaml"), str(REPO / "scenarios" / "mavlink_launch.yaml")]
    run = cli(*files, "--attach", "/catapult", "--mavlink", gcs, "--junit", str(out), env=env)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "PASS nominal launch" in run.stdout and "2 of 2 scenarios passed" in run.stdout
    suite = ET.parse(out).getroot().find("testsuite")
    assert suite.get("tests") == "2" and suite.get("failures") == "0" and suite.get("errors") == "0"
    assert [c.get("name") for c in suite.iter("testcase")] == ["nominal launch", "launch over MAVLink"]


@pytest.mark.ros
def test_cli_start_exit_1_names_step_expected_and_got(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text("start: {time_scale: 10.0, charge: instant}\nsteps:\n  - expect: {state: SAFE}\n  - call: {command: release, expect: refused}\n")
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: wrong speed\nstart: {time_scale: 10.0, charge: instant}\nsteps:\n"
        "  - call: arm\n"
        "  - expect: {prediction: {launch_speed: [99.0, 0.1]}}\n"
        "  - call: abort\n"
    )
    out = tmp_path / "junit.xml"
    run = cli(str(good), str(bad), "--junit", str(out), cwd=tmp_path)
    assert run.returncode == 1, run.stdout + run.stderr
    expected_speed = _model(()).launch_speed
    fail = next(line for line in run.stdout.splitlines() if line.startswith("FAIL wrong speed"))
    assert "step 2 (line 5, expect prediction)" in fail and "99 ± 0.1" in fail, fail
    assert f"{expected_speed:.4f}"[:5] in fail, fail  # what came: the twin's prediction
    assert "PASS good" in run.stdout and "1 of 2 scenarios passed" in run.stdout
    cases = {c.get("name"): c for c in ET.parse(out).getroot().iter("testcase")}
    assert set(cases) == {"good", "wrong speed"}
    assert cases["good"].find("failure") is None
    failure = cases["wrong speed"].find("failure")
    assert failure is not None and "step 2 (line 5, expect prediction)" in failure.get("message")


MALFORMED = [
    ("steps:\n  - call: arm\n  - launch: now\n", 3, "unknown step 'launch'"),
    ("- call: arm\n- wait: {state: READY, within: 5}\n", 2, "unknown state 'READY'"),
    ("- call: fire\n", 1, "unknown command 'fire'"),
    ("- expect: {launch_speed: [17.5]}\n", 1, "[expected, tolerance]"),
    ("- expect: {state: SAFE, launch_speed: [17.5, 0.1]}\n", 1, "exactly one of"),
    ("- sleep: -1\n", 1, "sleep must be a number >= 0"),
    ("- call: arm\n- wait: {state: ARMED, within: 5\n", 3, "not valid YAML"),
    ("steps:\n  - call: arm\nstep: []\n", 3, "unknown key 'step'"),
    ("- mavlink: {command: MAV_CMD_LAUNCH_NOW}\n", 1, "unknown command 'MAV_CMD_LAUNCH_NOW'"),
    ("- expect: {report: {top_speed: [1, 1]}}\n", 1, "not a LaunchResult field"),
    ("name: x\nstart: {charge: slow}\nsteps: [{call: arm}]\n", 2, "charge must be real or instant"),
    ("- set: {uav.mass: 80}\n- set: {uav.mass: 80, uav.mass: 81}\n", 2, "duplicate key 'uav.mass'"),
    ("[]\n", 1, "non-empty list"),
]


@pytest.mark.parametrize(("text", "line", "what"), MALFORMED, ids=[m[2] for m in MALFORMED])
def test_malformed_file_names_its_line(text, line, what):
    with pytest.raises(ScenarioFileError) as err:
        parse(text, "x.yaml")
    assert err.value.line == line, str(err.value)
    assert str(err.value).startswith(f"x.yaml:{line}: ") and what in str(err.value), str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.process
def test_cli_malformed_file_exit_2_one_line(tmp_path):
    bad = tmp_path / "typo.yaml"
    bad.write_text("name: typo\nsteps:\n  - call: arm\n  - wiat: {state: ARMED}\n")
    run = cli(str(bad), cwd=tmp_path)
    assert run.returncode == 2, run.stdout + run.stderr
    assert run.stdout == ""
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "typo.yaml:4: unknown step 'wiat'" in lines[0], run.stderr

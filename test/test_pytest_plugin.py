"""The pytest plug-in (``catapult_twin`` fixture, pytest11 entry point) and ``charge.instant``.

The fixture is exercised the way a ground-station team uses it: a tiny test file in a fresh
directory, run by a separate ``python -m pytest`` that finds the plug-in only through the
installed entry point. Expected launch speeds come from the offline model.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from catapult_twin.client.process import _float_keys
from catapult_twin.client.scenario import free_udp_port
from catapult_twin.model import config, simulate
from catapult_twin.plugin_api.observers import load_plugins
from catapult_twin.twin.charging import charge_for
from catapult_twin.twin.faults import FAULT_KEYS
from catapult_twin.twin.keys import NODE_KEYS

REPO = Path(__file__).resolve().parents[1]
#: A real charge at the paper's 150 L/min takes 111 s of node time: 11 s of wall time at time_scale 10.
REAL_CHARGE_WALL_S = 111.0 / 10.0


def run_pytest(directory: Path, source: str, *args: str) -> subprocess.CompletedProcess:
    """``python -m pytest`` on ``source`` in ``directory`` (its own rootdir: none of this repo's conftest)."""
    (directory / "test_tiny.py").write_text(textwrap.dedent(source))
    (directory / "pytest.ini").write_text("[pytest]\n")
    env = dict(os.environ)
    env.pop("PYTEST_ADDOPTS", None)
    env.pop("PYTEST_PLUGINS", None)
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", "-rA", *args, "test_tiny.py"],
        cwd=directory, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def test_plugin_is_loaded_in_this_suite_without_clash(request):
    plugin = request.config.pluginmanager.get_plugin("catapult_twin")
    assert plugin is not None, "the pytest11 entry point is not installed"
    assert plugin.__name__ == "catapult_twin.client.pytest_plugin"
    import conftest

    assert not hasattr(conftest, "catapult_twin"), "test/conftest.py would shadow the kit's fixture"


@pytest.mark.process
def test_fixture_listed_and_switched_off(tmp_path):
    listed = run_pytest(tmp_path, "def test_nothing():\n    pass\n", "--fixtures")
    assert listed.returncode == 0, listed.stdout + listed.stderr
    assert "catapult_twin" in listed.stdout and "pytest_plugin.py" in listed.stdout, listed.stdout[-3000:]
    off = run_pytest(tmp_path, "def test_uses(catapult_twin):\n    pass\n", "-p", "no:catapult_twin")
    assert off.returncode == 1 and "fixture 'catapult_twin' not found" in off.stdout, off.stdout[-3000:]


@pytest.mark.ros
def test_two_twins_in_one_test_launch_as_the_model_says(tmp_path, monkeypatch):
    speeds = {m: simulate(config.load(overrides={"uav.mass": m}), series=False).result.launch_speed for m in (40.0, 50.0)}
    source = f"""
        import json, os
        from pathlib import Path

        def test_two(catapult_twin, tmp_path):
            light = catapult_twin(params={{"uav.mass": 40}}, mavlink_url="udpout:127.0.0.1:9", time_scale=10.0,
                                  charge="instant", log_dir=tmp_path / "logs")
            pad2 = catapult_twin(node="pad2", time_scale=10.0, charge="instant")
            assert light.domain != pad2.domain and light.node_name == "/catapult" and pad2.node_name == "/pad2"
            assert light.get_params("uav.mass", "charge.instant") == {{"uav.mass": 40.0, "charge.instant": True}}
            assert light.arm().success and pad2.arm().success
            # instant: ARMED long before the {REAL_CHARGE_WALL_S:.0f} s wall a real charge takes at time_scale 10
            light.wait_for_state("ARMED", timeout=5.0)
            pad2.wait_for_state("ARMED", timeout=5.0)
            assert light.release().success
            v_light = light.launch_speed(timeout=10.0)
            assert pad2.state == "ARMED", "the twins are independent"
            assert pad2.release().success
            v_pad2 = pad2.launch_speed(timeout=10.0)
            light.wait_for_state("LAUNCHED", timeout=15.0)
            Path(os.environ["TINY_OUT"]).write_text(json.dumps({{"light": v_light, "pad2": v_pad2,
                "logs": str(tmp_path / "logs")}}))  # complete once the twin has stopped (teardown)
        """
    out = tmp_path / "out.json"
    monkeypatch.setenv("TINY_OUT", str(out))
    run = run_pytest(tmp_path, source)
    assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-3000:]
    got = json.loads(out.read_text())
    assert got["light"] == pytest.approx(speeds[40.0], rel=0.005)
    assert got["pad2"] == pytest.approx(speeds[50.0], rel=0.005)
    logs = sorted(Path(got["logs"]).iterdir())
    assert [p.suffix for p in logs] == [".mcap"], logs


@pytest.mark.ros
def test_a_twin_that_dies_fails_the_test_and_a_traceback_at_exit_is_an_error(tmp_path):
    crashing = tmp_path / "crashing_sim"
    # the real node, then a traceback and status 1 when it has shut down (argv: -m catapult_twin sim ...)
    crashing.write_text(
        f"#!{sys.executable}\nimport sys\nfrom catapult_twin.node.main import main\n"
        "main(sys.argv[4:])\nraise RuntimeError('broke while shutting down')\n"
    )
    crashing.chmod(0o755)
    source = f"""
        import os, signal

        def test_killed(catapult_twin):
            twin = catapult_twin(time_scale=10.0, charge="instant")
            os.kill(twin.process.pid, signal.SIGKILL)
            twin.process.proc.wait(timeout=10)

        def test_traceback_at_exit(catapult_twin):
            twin = catapult_twin(python={str(crashing)!r})
            assert twin.state == "SAFE"
        """
    run = run_pytest(tmp_path, source)
    text = run.stdout
    assert run.returncode == 1, text[-6000:]
    assert "1 failed" in text and "1 passed" in text and "1 error" in text, text[-3000:]
    assert "FAILED test_tiny.py::test_killed" in text and "exited with status -9" in text, text[-6000:]
    assert "ERROR at teardown of test_traceback_at_exit" in text, text[-6000:]
    assert "exited with status 1" in text and "RuntimeError: broke while shutting down" in text, text[-6000:]


def test_float_keys_match_the_node_declarations():
    declared = {k.name for k in NODE_KEYS if k.type is float}
    declared |= {k.name for k in FAULT_KEYS if type(k.default) is float}
    declared |= {s.name for m in load_plugins() for s in m.PARAMETERS if type(s.default) is float}
    declared |= {k.name for k in config.SCHEMA.values() if k.type is float}
    assert _float_keys() == declared


def test_instant_charge_is_at_the_target_at_once():
    params = config.load()
    real = charge_for(params, 150e-3 / 60.0)
    instant = charge_for(params, 150e-3 / 60.0, instant=True)
    # docs/model.md eq. 11.2: (p_charge - p0) (V_r + l0 f_p) / (p0 Q), 111 s for the paper's case
    volume = params.receiver.volume + params.cylinder.dead_length * params.piston_area
    p0 = params.environment.ambient_pressure
    assert real.duration == pytest.approx(params.receiver.charge_pressure_gauge * volume / (p0 * 150e-3 / 60.0))
    assert real.duration > 100.0
    assert instant.duration == 0.0 and instant.done(0.0)
    assert instant.pressure(0.0) == instant.pressure(50.0) == p0 + params.receiver.charge_pressure_gauge


@pytest.mark.ros
def test_the_first_test_of_docs_testing_md_passes(tmp_path):
    page = (REPO / "docs" / "testing.md").read_text()
    source = re.search(r"```python\n(.*?)```", page, re.S)[1]
    body = [line for line in source.splitlines() if line.strip() and not line.startswith(("from ", "import "))]
    assert len(body) <= 10, f"the first test is {len(body)} lines"
    # the page's fixed port, swapped for one that is free here
    run = run_pytest(tmp_path, source.replace("14551", str(free_udp_port())))
    assert run.returncode == 0 and "1 passed" in run.stdout, run.stdout[-6000:] + run.stderr[-3000:]
    expected = simulate(config.load(overrides={"uav.mass": 40.0}), series=False).result.launch_speed
    assert 18.5 < expected < 19.5, "the page's bounds bracket the offline model"


@pytest.mark.ros
def test_instant_charge_keeps_the_charge_timeout_margin(catapult_twin):
    # the suite's own run has the plug-in too: its fixture, in-process
    twin = catapult_twin(params={"fault.valve_stuck_closed": True}, time_scale=10.0, charge="instant")
    assert twin.arm().success
    twin.wait_for_state("FAULT", timeout=10.0)  # 2 s of twin time, 0.2 s of wall time
    faults = twin.diagnostics(timeout=5.0, fresh=True)["faults"]
    # faults.md: timeout = 1.5 x nominal duration (0 when instant) + 2 s margin
    assert "ARMED not reached within 2.00 s of arm" in faults.message, faults.message
    assert faults.values["cause"] == "fault.valve_stuck_closed"

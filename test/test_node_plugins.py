"""The plug-in contract (catapult_twin/observers.py) end to end, with a small fake plug-in.

The fake is written to a temp dir and added to ``observers.PLUGINS`` in the node process;
it logs every hook to a JSON-lines file that the test then checks against the contract
(twin_events.TwinObserver) and against the offline model.
"""

from __future__ import annotations

import itertools
import json
import sys
import textwrap

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from shared import PYTHON, SPEED_RTOL_NODE, attached_peak_g, independent_run
from std_msgs.msg import String

from catapult_twin.client.process import RawTwinProcess
from catapult_twin.client.ros_probe import RosProbe
from catapult_twin.model import config, simulate
from catapult_twin.node.ros_interfaces import TOPICS

pytestmark = [pytest.mark.ros]

FAKE = textwrap.dedent(
    '''
    """A fake plug-in: logs every TwinObserver hook to fake.path; releases when ARMED."""
    import json

    from catapult_twin.plugin_api.observers import ParamSpec
    from catapult_twin.plugin_api.events import DiagnosticEntry, TwinObserver

    PARAMETERS = (
        ParamSpec("fake.path", "", "log file of the fake plug-in (path)"),
        ParamSpec("fake.gain", 1.5, "a settable number [-]", lo=0.0, hi=10.0, read_only=False),
        ParamSpec("fake.mode", "auto", "release mode", choices=("auto", "manual"), read_only=False),
    )

    class Fake(TwinObserver):
        def __init__(self, values, context):
            self.ctx = context
            self.f = open(values["fake.path"], "w")
            self.armed = False
            self.released = False
            self.samples = []
            self.log("create", values=values, node=context.node_name, boot_ns=context.boot_ns, now=context.now_ns())

        def log(self, hook, **kw):
            self.f.write(json.dumps({"hook": hook, **kw}, default=repr) + "\\n")
            self.f.flush()

        def on_advertise(self, topic, type_name, qos):
            self.log("on_advertise", topic=topic, type=type_name, depth=qos.depth)

        def on_publish(self, topic, msg, stamp_ns):
            if "joint_states" not in topic:
                self.log("on_publish", topic=topic, stamp=stamp_ns)

        def on_state(self, state, previous, reason, stamp_ns):
            self.armed = state == "ARMED"
            self.log("on_state", state=state, previous=previous, reason=reason)

        def on_arm(self, params, prediction, launch_number, stamp_ns):
            self.log("on_arm", n=launch_number, speed=prediction.launch_speed, mass=params.uav.mass)

        def on_release(self, stamp_ns):
            self.log("on_release", stamp=stamp_ns)

        def on_sample(self, sample, stamp_ns):
            self.samples.append((sample.t, stamp_ns, sample.phase))

        def on_separation(self, separation, peak_accel_g, stamp_ns):
            self.log("on_separation", t=separation.t, v=separation.v, peak_g=peak_accel_g, stamp=stamp_ns)

        def on_settled(self, result, stamp_ns):
            self.log("on_settled", result=result.to_dict(), stamp=stamp_ns)

        def on_launch_end(self, reason, result, stamp_ns):
            self.log("on_launch_end", reason=reason, samples=self.samples)

        def on_command(self, command, source, result, stamp_ns):
            self.log("on_command", command=command, source=source, accepted=result.accepted, message=result.message)

        def on_fault(self, name, message, stamp_ns):
            self.log("on_fault", name=name, message=message)

        def poll(self, stamp_ns):
            if self.armed and not self.released:
                self.released = True
                r = self.ctx.request("release", "fake")
                self.log("request", accepted=r.accepted, message=r.message)

        def diagnostics(self):
            return [DiagnosticEntry("fake plug-in", 1, "fake warn", {"samples": str(len(self.samples))})]

        def reconfigure(self, values):
            self.log("reconfigure", values=values)

        def close(self):
            self.log("close")
            self.f.close()

    def create(values, context):
        return Fake(values, context)
    '''
)

BOOT = (
    "import sys, catapult_twin.plugin_api.observers as o; o.PLUGINS.append('fake_twin_plugin'); "
    "from catapult_twin.node.main import main; sys.exit(main(sys.argv[1:]))"
)


def read_log(path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_plugin_contract(ros_domain, tmp_path):
    (tmp_path / "fake_twin_plugin.py").write_text(FAKE)
    log_path = tmp_path / "fake.jsonl"
    scale = 10.0
    argv = [PYTHON, "-c", BOOT, "--ros-args", "-p", f"fake.path:={log_path}", "-p", "compressor.free_air_flow:=2.5", "-p", f"time_scale:={scale}", "-p", "log.enabled:=false", "-p", "mavlink.enabled:=false"]
    env = {"PYTHONPATH": f"{tmp_path}:{sys.path[0]}"}
    twin = RawTwinProcess(ros_domain, argv=argv, env=env)
    with twin, RosProbe(ros_domain) as ros:
        state = ros.subscribe_latched("/catapult/state", String)
        diags = ros.subscribe("/diagnostics", DiagnosticArray)
        ros.wait_for_service("/catapult/arm", 30.0)
        ros.wait_for_state("/catapult/state", "SAFE", 30.0)
        # the plug-in's parameters are declared; read-only ones refuse a set, settable ones reach reconfigure()
        values = ros.get_parameters("/catapult", ["fake.gain", "fake.mode", "fake.path"])
        assert values == {"fake.gain": 1.5, "fake.mode": "auto", "fake.path": str(log_path)}
        assert not ros.set_parameters("/catapult", {"fake.path": "/tmp/elsewhere"})[0].successful
        assert not ros.set_parameters("/catapult", {"fake.gain": 11.0})[0].successful
        assert not ros.set_parameters("/catapult", {"fake.mode": "sometimes"})[0].successful
        assert ros.set_parameters("/catapult", {"fake.gain": 2.0})[0].successful
        # arm over ROS; the plug-in releases through context.request when it sees ARMED
        assert ros.trigger("/catapult/arm").success
        ros.wait_for_state("/catapult/state", "LAUNCHED", 30.0)
        assert [m.data for _, m in state] == ["SAFE", "CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED"]
        ros.wait_for(
            lambda: any(s.name == "fake plug-in" for _, m in diags for s in m.status), 5.0, "the plug-in's status in /diagnostics"
        )
        launched_at = next(t for t, m in state if m.data == "LAUNCHED")
        lost = int(ros.loop_status(launched_at)["lost_steps"])
        # a second launch aborted while charging (slow compressor) ends with on_launch_end("aborted")
        assert ros.trigger("/catapult/reset").success
        ros.wait_for_state("/catapult/state", "SAFE", 10.0)
        assert ros.set_parameters("/catapult", {"compressor.free_air_flow": 0.0025})[0].successful
        assert ros.trigger("/catapult/arm").success
        ros.wait_for_state("/catapult/state", "CHARGING", 10.0)
        assert ros.trigger("/catapult/abort").success
        ros.wait_for_state("/catapult/state", "SAFE", 10.0)
    events = read_log(log_path)
    hooks = [e["hook"] for e in events]
    assert hooks[0] == "create" and hooks[-1] == "close"
    assert events[0]["node"] == "catapult"

    advertised = {e["topic"] for e in events if e["hook"] == "on_advertise"}
    expected_topics = {t.name.replace("~", "/catapult") for t in TOPICS} | {"/clock"}
    assert advertised == expected_topics
    published = {e["topic"] for e in events if e["hook"] == "on_publish"}
    assert {"/catapult/state", "/catapult/launch_speed", "/catapult/launch_report", "/catapult/predicted_launch", "/diagnostics"} <= published

    assert [e["values"] for e in events if e["hook"] == "reconfigure"] == [{"fake.gain": 2.0}]
    order = [h for h in hooks if h in ("on_arm", "on_release", "on_separation", "on_settled", "on_launch_end")]
    assert order == ["on_arm", "on_release", "on_separation", "on_settled", "on_launch_end", "on_arm", "on_launch_end"]
    assert [e["reason"] for e in events if e["hook"] == "on_launch_end"] == ["settled", "aborted"]
    assert [e["n"] for e in events if e["hook"] == "on_arm"] == [1, 2]
    req = next(e for e in events if e["hook"] == "request")
    assert req["accepted"], req
    assert any(e["hook"] == "on_command" and e["source"] == "fake" and e["command"] == "release" for e in events)

    # every physics step after release, each exactly dt, stamped release + t
    offline = simulate(config.load(), series=False).result
    end = next(e for e in events if e["hook"] == "on_launch_end")  # the first launch
    assert end["reason"] == "settled"
    samples = end["samples"]
    dt = 0.001
    ts = [s[0] for s in samples]
    assert ts[0] == pytest.approx(dt, abs=1e-9)
    assert max(abs(b - a - dt) for a, b in itertools.pairwise(ts)) < 1e-9, "a stretched or skipped step"
    settle_end = offline.separation_time + offline.settle_time + 0.1  # the settle window (docs/model.md eq. 9.2)
    assert ts[-1] == pytest.approx(settle_end, abs=2 * dt)
    release = next(e for e in events if e["hook"] == "on_release")["stamp"]
    # stamp = release + t, plus dt for every step given up before it: a host freeze of more
    # than 250 ms wall moves the anchor by the lost steps (counted on /diagnostics)
    shifts = [(stamp - release - t * 1e9) / (dt * 1e9) for t, stamp, _ in samples]
    assert max(abs(k - round(k)) for k in shifts) < 1e-3, "stamps are not release + t (+ whole lost steps)"
    shifts = [round(k) for k in shifts]
    assert shifts[0] >= 0 and shifts == sorted(shifts) and shifts[-1] == lost, (lost, sorted(set(shifts)))
    sep = next(e for e in events if e["hook"] == "on_separation")
    sep_shift = next(k for (t, _, _), k in zip(samples, shifts) if t >= sep["t"])
    assert sep["stamp"] - release - sep_shift * dt * 1e9 == pytest.approx(sep["t"] * 1e9, abs=1e3)
    reference = independent_run()  # test/independent.py, the default preset
    assert sep["v"] == pytest.approx(reference.launch_speed, rel=SPEED_RTOL_NODE)
    assert sep["peak_g"] == pytest.approx(attached_peak_g(reference), rel=1e-6)  # at release, on the grid's first sample
    settled = next(e for e in events if e["hook"] == "on_settled")
    assert settled["result"]["launch_speed"] == sep["v"]

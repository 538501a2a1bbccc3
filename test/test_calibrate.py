"""``catapult-twin calibrate``: parameters of a real node's launch recovered from its MCAP log.

The node launches with a known roller friction, piston gap and a charge 3 % above the preset's,
its pressure sensor noisy (fault.pressure_sensor = noisy); the fit starts 30 % off on each and
must land within 2 % of every true value, each inside its 95 % interval. The params file it
writes must be taken by the node as is. Logs without a launch, or without a topic, are refused
with one line and exit status 2.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from catapult_twin.cli import main
from catapult_twin.log.mcap_writer import McapWriter
from catapult_twin.log.reader import read
from catapult_twin.model import config, simulate
from catapult_twin.studies.calibrate import fit, noise_estimate
from catapult_twin.studies.calibration_data import LaunchData, Series

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
PRESET = config.default_preset()
NOMINAL_CHARGE = config.load().receiver.charge_pressure_gauge
#: The launcher as it really is (what the fit must find).
TRUTH = {
    "trolley.roller_friction": 0.036,
    "cylinder.piston_gap": 0.3e-3,
    "receiver.charge_pressure_gauge": NOMINAL_CHARGE * 1.03,
}
#: The pressure transducer's noise, Pa (1 sigma).
PRESSURE_NOISE = 5000.0



def test_noise_estimate_of_a_sampled_smooth_signal():
    t = np.linspace(0.0, 2.0, 2001)
    rng = np.random.default_rng(3)
    y = 1e6 * np.exp(-t) * (1.0 + 0.1 * np.sin(8 * t)) + rng.normal(0.0, 3000.0, t.size)
    assert abs(noise_estimate(y) / 3000.0 - 1.0) < 0.08


def synthetic(params, pressure_noise: float = 0.0, every: int = 4, seed: int = 0) -> LaunchData:
    """A launch 'log' made from an offline run: samples every ``every`` steps, noise on the pressure."""
    run = simulate(params, series=True)
    t = run.series["t"][1::every]
    pick = lambda name: run.series[name][1::every]  # noqa: E731
    noise = np.random.default_rng(seed).normal(0.0, pressure_noise, t.size) if pressure_noise else 0.0
    return LaunchData(Path("synthetic.mcap"), Series(t, pick("s")), Series(t, pick("v")), Series(t, pick("p") + noise),
                      run.result.launch_speed, 0, "synthetic", 1e-6, float(t[-1]), {})  # fmt: skip


PRESET_250 = config.config_dir() / "paper_250kg.yaml"


def test_fit_recovers_a_leak_from_an_offline_launch_with_noisy_pressure():
    truth = config.load(PRESET_250, {"cylinder.piston_gap": 0.2e-3})
    data = synthetic(truth, pressure_noise=20e3, seed=2)
    f = fit([data], config.load(PRESET_250, {"cylinder.piston_gap": 0.26e-3}), ["cylinder.piston_gap"])
    (gap,) = [v for u, v in zip(f.unknowns, f.value, strict=True) if u.key]
    assert abs(gap / 0.2e-3 - 1.0) < 0.01
    lo, hi = f.interval[0]
    assert lo <= 0.2e-3 <= hi
    assert abs(f.noise[0]["pressure"] / 20e3 - 1.0) < 0.1, "the pressure weight is its noise"


def test_keys_that_act_alike_are_reported_as_indistinguishable():
    # the gas volume is receiver.volume + piston area * (cylinder.dead_length + x_p): the two only add up
    base = config.load(PRESET_250)
    f = fit([synthetic(base)], base, ["receiver.volume", "cylinder.dead_length"])
    text = " ".join(f.warnings)
    assert "receiver.volume and cylinder.dead_length cannot be told apart" in text or "singular" in text, f.warnings
    assert abs(f.correlation[0, 1]) > 0.95 or "singular" in text


@pytest.fixture(scope="module")
def twin_log(tmp_path_factory) -> Path:
    from conftest import next_domain_id
    from twin_log import record_launch

    params = {**TRUTH, "fault.pressure_sensor": "noisy", "fault.pressure_noise_std": PRESSURE_NOISE, "fault.seed": 7}
    return record_launch(next_domain_id(), tmp_path_factory.mktemp("twin") / "launches", params)


@pytest.fixture(scope="module")
def calibrated(twin_log, tmp_path_factory):
    """The CLI run from a preset 30 % off on each fitted key: (summary, output directory)."""
    work = tmp_path_factory.mktemp("calibrated")
    tree = yaml.safe_load(PRESET.read_text())
    off = {"trolley.roller_friction": 1.3, "cylinder.piston_gap": 0.7, "receiver.charge_pressure_gauge": 1.3}
    for key, factor in off.items():
        section, name = key.split(".")
        tree[section][name] = TRUTH[key] * factor
    start = work / "start.yaml"
    start.write_text(yaml.safe_dump(tree))
    out = work / "out"
    code = main(["calibrate", str(twin_log), "--fit", ",".join(TRUTH), "--from", str(start), "--out", str(out), "--quiet"])
    assert code == 0
    return json.loads((out / "calibration.json").read_text()), out


@pytest.mark.ros
@pytest.mark.slow
def test_recovers_friction_gap_and_charge_within_2_percent_inside_their_intervals(calibrated):
    summary, out = calibrated
    fitted = {x["key"]: x for x in summary["fitted"] if x["key"]}
    assert set(fitted) == set(TRUTH)
    for key, true in TRUTH.items():
        x = fitted[key]
        assert abs(x["start"] / true - 1.0) > 0.29, "the fit must start 30 % off"
        assert abs(x["value"] / true - 1.0) < 0.02, (key, x)
        lo, hi = x["ci95"]
        assert lo <= true <= hi, (key, x)
    log = summary["logs"][0]
    # the pressure channel's residual is the sensor's noise; the joint states are the model's own
    assert abs(log["rms"]["pressure"] / PRESSURE_NOISE - 1.0) < 0.1, log["rms"]
    assert log["rms"]["position"] < 1e-3 and log["rms"]["speed"] < 1e-2
    assert (out / f"residuals_{Path(log['file']).name.removesuffix('.mcap')}.png").read_bytes()[:8] == PNG_MAGIC
    names = summary["correlation"]["names"]
    matrix = np.array(summary["correlation"]["matrix"], dtype=float)
    assert matrix.shape == (len(names), len(names)) and np.allclose(np.diag(matrix), 1.0)
    md = (out / "calibration.md").read_text()
    assert "95 % interval" in md and "calibrated.params.yaml" in md


@pytest.mark.ros
@pytest.mark.slow
def test_params_file_is_taken_by_the_node_as_is(calibrated):
    from catapult_twin.client.process import TwinProcess

    summary, out = calibrated
    path = out / summary["params_file"]
    values = config.flatten(yaml.safe_load(path.read_text())["/**"]["ros__parameters"])
    config.build(values)  # every key known and valid
    assert set(values) == set(config.SCHEMA)
    fitted = {x["key"]: x["value"] for x in summary["fitted"] if x["key"]}
    for key, value in fitted.items():
        assert values[key] == value and type(values[key]) is float
    with TwinProcess(params_files=[path], work_dir=out / "twin") as twin:  # the kit's, on a domain of its own
        client = twin.connect(timeout=30.0)
        try:
            got = client.get_params(*fitted)
        finally:
            client.close()
        assert twin.alive(), twin.stderr_tail()
    assert twin.returncode == 0 and not twin.problems(), twin.problems()
    for key, value in fitted.items():
        assert math.isclose(got[key], value, rel_tol=0, abs_tol=0), (key, got[key], value)



def _copy(src: Path, dst: Path, keep) -> Path:
    """``src`` rewritten with only the messages (and channels) ``keep(topic, data)`` accepts."""
    log = read(src)
    with open(dst, "wb") as fh:
        w = McapWriter(fh, "ros2", "test", 1 << 20)
        ids, schemas, seq = {}, {}, {}
        for c in log.channels.values():
            if not keep(c.topic, None):
                continue
            if c.type_name not in schemas:
                schemas[c.type_name] = w.register_schema(c.type_name, c.schema_encoding, c.schema_text.encode())
            ids[c.id] = w.register_channel(c.topic, c.message_encoding, schemas[c.type_name], c.metadata)
        for log_time, pub, cid, data in log.messages:
            if cid in ids and keep(log.channels[cid].topic, data):
                seq[cid] = seq.get(cid, 0) + 1
                w.add_message(ids[cid], log_time, data, pub, seq[cid])
        w.finish()
    return dst


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize(
    ("case", "words"),
    [
        ("no_pressure", ["no pressure topic", "sensor_msgs/msg/FluidPressure"]),
        ("no_release", ["not a launch", "never becomes LAUNCHING"]),
        ("no_launch_speed_after_release", ["not a launch", "no launch_speed after the release"]),
        ("not_mcap", ["not an MCAP file"]),
    ],
)
def test_a_log_without_a_launch_or_a_topic_is_one_line_exit_2(case, words, twin_log, tmp_path, capsys):
    path = tmp_path / f"{case}.mcap"
    if case == "no_pressure":
        _copy(twin_log, path, lambda topic, data: not topic.endswith("/pressure"))
    elif case == "no_release":  # the state never says LAUNCHING, and no physics channel tells the release
        _copy(twin_log, path, lambda topic, data: not topic.endswith("/physics") and not (data is not None and topic.endswith("/state") and b"LAUNCHING" in data))
    elif case == "no_launch_speed_after_release":
        _copy(twin_log, path, lambda topic, data: data is None or not topic.endswith("/launch_speed"))  # the channel, no message
    else:
        path.write_bytes(b"not a log")
    code = main(["calibrate", str(path), "--fit", "trolley.roller_friction", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "o").exists()

"""``catapult-twin montecarlo``: sampling and truncation, statistics against independent
computations, reproducibility (serial, worker processes, a Dask LocalCluster: bit for bit),
sweep --dask, Sobol indices, CLI errors."""

from __future__ import annotations

import csv
import json
import math
import sys
from dataclasses import fields

import numpy as np
import pytest
from scipy import stats

from catapult_twin.cli import main
from catapult_twin.model import config
from catapult_twin.model.batch import BatchResult
from catapult_twin.model.config import ConfigError
from catapult_twin.model.constants import GRAVITY
from catapult_twin.studies import montecarlo as mc
from catapult_twin.studies import sampling
from catapult_twin.studies.runners import ProcessRunner, SerialRunner

PRESET_250 = str(config.config_dir() / "paper_250kg.yaml")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: The 250 kg case settles in ~1.3 s of physics (the 50 kg one in ~7 s): cheap launches for tests.
VARY_250 = ("uav.mass=normal:250:8", "receiver.charge_pressure_gauge=uniform:2.7e6:3.0e6", "trolley.roller_friction=triangular:0.02:0.03:0.05")


def base_250():
    return config.load(PRESET_250)


def varies(specs=VARY_250):
    return [sampling.parse_vary(s) for s in specs]


# --- parsing --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("uav.mas=normal:50:3", ["uav.mas", "unknown key", "did you mean uav.mass"]),
        ("uav.mass=normal:50", ["uav.mass", "normal:MEAN:STD", "(0, 10000] kg"]),
        ("uav.mass=gauss:50:3", ["uav.mass", "unknown distribution 'gauss'", "(0, 10000] kg"]),
        ("uav.mass=normal:50:-1", ["uav.mass", "STD must be > 0"]),
        ("uav.mass=uniform:60:50", ["uav.mass", "LO must be below HI"]),
        ("uav.mass=triangular:50:70:60", ["uav.mass", "LO <= MODE <= HI"]),
        ("uav.mass=normal:x:3", ["uav.mass", "MEAN 'x' is not a number"]),
        ("launcher.elevation_deg=uniform:70:80", ["launcher.elevation_deg", "lies inside the key's range", "[0, 60] deg"]),
        ("solver.method=uniform:0:1", ["solver.method", "only numeric keys"]),
        ("uav.mass", ["expected KEY=normal:MEAN:STD"]),
    ],
)
def test_bad_vary_spec_names_key_and_range(spec, words):
    with pytest.raises(ConfigError) as err:
        sampling.parse_vary(spec)
    text = str(err.value)
    assert "\n" not in text
    for w in words:
        assert w in text, (w, text)


# --- drawing --------------------------------------------------------------------------------


def test_truncation_redraws_out_of_range_values_into_the_truncated_distribution():
    # normal(1, 2) on (0, 10000] kg: P(x <= 0) = Phi(-0.5) = 0.3085 of the draws fall outside
    (v,) = varies(["uav.mass=normal:1:2"])
    n = 4000
    s = sampling.draw(config.load(), [v], n, seed=5)
    x = s.values[:, 0]
    assert np.all(x > 0.0)
    share_out = stats.norm.cdf(-0.5)
    expected = n * share_out / (1.0 - share_out)  # redraws are geometric: n p / (1 - p) on average
    assert abs(s.redrawn["uav.mass"] - expected) < 5.0 * math.sqrt(expected / (1.0 - share_out)), s.redrawn
    # the kept values follow the normal truncated at 0 (scipy's truncnorm, independently)
    truncated = stats.truncnorm((0.0 - 1.0) / 2.0, np.inf, loc=1.0, scale=2.0)
    assert stats.kstest(x, truncated.cdf).pvalue > 1e-3
    assert [float(p.uav.mass) for p in s.params] == list(x)


def test_samples_failing_the_cross_checks_are_redrawn_whole():
    # charge above the rated maximum 3 MPa is refused by config.validate: about half of U(2.5, 3.5) MPa
    (v,) = varies(["receiver.charge_pressure_gauge=uniform:2.5e6:3.5e6"])
    s = sampling.draw(config.load(), [v], 400, seed=1)
    assert np.all(s.values[:, 0] <= 3.0e6) and s.values[:, 0].min() >= 2.5e6
    assert 300 < s.rejected < 550, s.rejected  # geometric, mean 400 (p = 1/2)
    assert s.redrawn["receiver.charge_pressure_gauge"] == 0  # inside the key's own range (0, 1e8] Pa


def test_chunks_draw_from_spawned_seed_sequences():
    vs = varies(["uav.mass=normal:250:8", "trolley.roller_friction=uniform:0.02:0.05"])
    s = sampling.draw(base_250(), vs, 5, seed=11, chunk_size=2)
    assert s.chunk.tolist() == [0, 0, 1, 1, 2]
    for c, sl in enumerate([slice(0, 2), slice(2, 4), slice(4, 5)]):
        rng = np.random.default_rng(np.random.SeedSequence(11).spawn(3)[c])  # independently of sampling.py
        size = sl.stop - sl.start
        np.testing.assert_array_equal(s.values[sl, 0], rng.normal(250.0, 8.0, size))
        np.testing.assert_array_equal(s.values[sl, 1], rng.uniform(0.02, 0.05, size))
    # a chunk does not depend on how many samples follow it
    longer = sampling.draw(base_250(), vs, 9, seed=11, chunk_size=2)
    np.testing.assert_array_equal(longer.values[:4], s.values[:4])


def test_integer_keys_are_drawn_whole():
    (v,) = varies(["cylinder.labyrinth_grooves=uniform:0:6"])
    s = sampling.draw(config.load(), [v], 50, seed=2)
    assert np.all(s.values == np.round(s.values)) and {p.cylinder.labyrinth_grooves for p in s.params} <= set(range(7))


# --- the study ------------------------------------------------------------------------------

N = 12
CHUNK = 4


@pytest.fixture(scope="module")
def serial():
    return mc.run_montecarlo(base_250(), varies(), N, seed=3, runner=SerialRunner(), chunk_size=CHUNK)


def assert_same(a: BatchResult, b: BatchResult) -> None:
    for f in fields(BatchResult):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f.name


def test_worker_processes_give_the_serial_results_bit_for_bit(serial):
    again = mc.run_montecarlo(base_250(), varies(), N, seed=3, runner=ProcessRunner(2), chunk_size=CHUNK)
    np.testing.assert_array_equal(again.samples.values, serial.samples.values)
    assert_same(again.result, serial.result)


def test_each_sample_is_its_own_simulate_batch_run(serial):
    from catapult_twin.model import simulate

    for i in (0, 7):
        one = simulate(serial.samples.params[i], series=False).result
        assert math.isclose(one.launch_speed, serial.result.launch_speed[i], rel_tol=1e-12)
        assert math.isclose(one.peak_launch_accel_g, serial.result.peak_launch_accel_g[i], rel_tol=1e-12)


def test_statistics_and_probabilities_against_independent_computations(serial):
    speed = serial.result.launch_speed
    st = mc.statistics(speed)
    assert st["n"] == N
    assert math.isclose(st["mean"], sum(speed) / N, rel_tol=1e-12)
    assert math.isclose(st["std"], math.sqrt(sum((x - sum(speed) / N) ** 2 for x in speed) / (N - 1)), rel_tol=1e-9)
    ranked = sorted(speed)
    # linear interpolation between order statistics at (N - 1) q
    for q in (5, 50, 95):
        h = (N - 1) * q / 100.0
        lo = math.floor(h)
        expected = ranked[lo] + (h - lo) * (ranked[min(lo + 1, N - 1)] - ranked[lo])
        assert math.isclose(st[f"p{q}"], expected, rel_tol=1e-12)
    # speed margin: docs/model.md §10 from the sampled parameters
    for i, p in enumerate(serial.samples.params):
        lift_off = math.sqrt(2 * p.uav.mass * GRAVITY * math.cos(math.radians(p.launcher.elevation_deg)) / (p.environment.air_density * p.wing_area * p.uav.lift_coefficient))
        assert math.isclose(serial.speed_margin[i], speed[i] / lift_off, rel_tol=1e-12)
    # a limit half-way through the peaks: the event count is what a direct count gives
    peaks = serial.result.peak_launch_accel_g
    limit = float(np.median(peaks))
    judged = mc.MonteCarlo(**{**serial.__dict__, "limits": mc.Limits(12.0, limit, 1.1)})
    probs = mc.probabilities(judged)
    k = sum(1 for x in peaks if x > limit)
    assert probs["peak_above_max_accel"]["k"] == k
    z = stats.norm.ppf(0.975)
    p_hat = k / N
    centre = (p_hat + z * z / (2 * N)) / (1 + z * z / N)
    half = z * math.sqrt(p_hat * (1 - p_hat) / N + z * z / (4 * N * N)) / (1 + z * z / N)
    assert np.allclose(probs["peak_above_max_accel"]["ci95"], [centre - half, centre + half], rtol=1e-9)
    assert probs["no_launch"]["k"] == 0 and probs["no_launch"]["ci95"][0] == 0.0


def test_limit_keys_agree_with_the_node():
    pytest.importorskip("rclpy")
    from catapult_twin.twin.keys import NODE_KEY

    assert set(mc.LIMIT_KEYS) == {"uav.min_launch_speed", "uav.max_accel_g", "uav.min_speed_margin"}
    for name in mc.LIMIT_KEYS:  # the three arm-check keys, the margin among them
        node, ours = NODE_KEY[name], mc.LIMIT_KEYS[name]
        assert (node.default, node.lo, node.hi, node.lo_open, node.unit) == (ours.default, ours.lo, ours.hi, ours.lo_open, ours.unit), name


# --- Dask -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dask_address():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def test_dask_cluster_gives_the_serial_results_bit_for_bit(serial, dask_address):
    from catapult_twin.studies.runners import DaskRunner

    assert dask_address.startswith("tcp://127.0.0.1:")
    runner = DaskRunner(dask_address)
    try:
        on_dask = mc.run_montecarlo(base_250(), varies(), N, seed=3, runner=runner, chunk_size=CHUNK)
    finally:
        runner.close()
    np.testing.assert_array_equal(on_dask.samples.values, serial.samples.values)
    assert_same(on_dask.result, serial.result)


@pytest.mark.parametrize("extra", [[], ["--target-speed", "17.5", "--until", "separation"]])
def test_sweep_on_dask_equals_the_local_sweep(extra, dask_address, tmp_path, capsys):
    args = ["sweep", "uav.mass=230:270:5", PRESET_250, "--no-plot", "--quiet", *extra]
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    assert main([*args, "--out", str(tmp_path / "dask"), "--dask", dask_address]) == 0
    local = (tmp_path / "local" / "sweep.csv").read_text()
    assert local == (tmp_path / "dask" / "sweep.csv").read_text() and len(local.splitlines()) == 6


def test_dask_option_without_dask_says_how_to_install(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    code = main(["montecarlo", PRESET_250, "--vary", VARY_250[0], "--n", "2", "--dask", "tcp://127.0.0.1:1", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "pip install 'catapult_twin[studies]'" in err, err


# --- the command ----------------------------------------------------------------------------


def _strict_json(text: str):
    def refuse(name):
        raise AssertionError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_cli_writes_samples_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "mc"
    argv = ["montecarlo", PRESET_250, *[a for v in VARY_250 for a in ("--vary", v)], "--set", "uav.max_accel_g=4.5",
            "--n", "8", "--seed", "4", "--out", str(out), "--json", "--sobol", "4"]  # fmt: skip
    assert main(argv) == 0
    printed = _strict_json(capsys.readouterr().out)
    assert printed == _strict_json((out / "summary.json").read_text())
    rows = list(csv.DictReader((out / "samples.csv").open()))
    assert len(rows) == 8 and rows[0]["uav.mass"] and "speed_margin" in rows[0] and "outcome" in rows[0]
    speeds = [float(r["launch_speed"]) for r in rows]
    assert math.isclose(printed["statistics"]["launch_speed"]["mean"], sum(speeds) / 8, rel_tol=1e-12)
    k = sum(1 for r in rows if float(r["peak_launch_accel_g"]) > 4.5)
    assert printed["probabilities"]["peak_above_max_accel"]["k"] == k and printed["limits"]["uav.max_accel_g"] == 4.5
    assert set(printed["probabilities"]) >= {"below_safe_speed", "peak_above_max_accel", "end_stop", "rear_stop", "no_launch"}
    assert [v["key"] for v in printed["vary"]] == [v.split("=")[0] for v in VARY_250]
    assert printed["sensitivity"]["sobol"]["runs"] == 4 * (len(VARY_250) + 2)
    for png in ("histograms.png", "sensitivity.png"):
        assert (out / png).read_bytes()[:8] == PNG_MAGIC
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(out / "samples.parquet")
    assert table.num_rows == 8 and table.column("launch_speed").to_pylist() == speeds
    md = (out / "summary.md").read_text()
    assert "95 % Wilson" in md and "histograms.png" in md


def test_sobol_ranks_the_charge_above_the_bearing_friction():
    from catapult_twin.studies.sensitivity import sobol

    vs = varies(["receiver.charge_pressure_gauge=uniform:2.6e6:3.0e6", "pulley.bearing_friction=uniform:0.001:0.003"])
    info = sobol(base_250(), vs, n_base=16, seed=1)
    idx = info["indices"]["launch_speed"]
    assert idx["receiver.charge_pressure_gauge"]["ST"] > 0.9 > 0.1 > idx["pulley.bearing_friction"]["ST"]


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--vary", "uav.mass=normal:50"], ["uav.mass", "normal:MEAN:STD", "(0, 10000] kg"]),
        (["--vary", "launcher.elevation_deg=uniform:61:70"], ["launcher.elevation_deg", "[0, 60] deg"]),
        (["--vary", "uav.mass=normal:250:8", "--sobol", "6"], ["power of two"]),
        (["--vary", "uav.mass=normal:250:8", "--set", "uav.max_accel_g=0"], ["uav.max_accel_g", "(0, 100] g"]),
        (["--vary", "uav.mass=normal:250:8", "--n", "0"], ["--n"]),
        ([], ["--vary"]),
    ],
)
def test_cli_errors_are_one_line_exit_2(extra, words, tmp_path, capsys):
    assert main(["montecarlo", PRESET_250, *extra, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "o").exists()

"""The noisy pressure sensor (``fault.pressure_sensor: noisy``) reads what a sensor can show:
within its range, never negative or off scale, offline and live.
"""

from __future__ import annotations

import time

import pytest
from fault_node import NODE, client_logs, node

from catapult_twin.client.ros_probe import RosProbe

ros = pytest.mark.ros

def test_a_noisy_pressure_sensor_reads_within_its_range():
    from statistics import NormalDist

    from catapult_twin.twin.faults import PressureSensor

    ambient, max_gauge = 101325.0, 3.0e6
    full_scale = 1.5 * (ambient + max_gauge)  # msg_docs/faults.md: 1.5 x the rated maximum, absolute
    sensor = PressureSensor("noisy", 1.0e7, seed=3)
    got = [sensor.read(ambient, full_scale) for _ in range(4000)]
    assert min(got) == 0.0 and max(got) == full_scale
    # clamped, not redrawn: the share at each end is the normal's tail beyond it
    tail = NormalDist(ambient, 1.0e7)
    assert got.count(0.0) / len(got) == pytest.approx(tail.cdf(0.0), abs=0.03)
    assert got.count(full_scale) / len(got) == pytest.approx(1.0 - tail.cdf(full_scale), abs=0.03)
    stuck = PressureSensor("stuck")
    assert stuck.read(2.0e6, 1.0e6) == 1.0e6  # a stuck transducer too shows no more than its span


@ros
def test_the_live_noisy_sensor_publishes_no_negative_or_off_scale_pressure(ros_domain, tmp_path):
    from fault_node import preset_flat

    flat = preset_flat()
    full_scale = 1.5 * (flat["environment.ambient_pressure"] + flat["receiver.max_pressure_gauge"])
    with node(ros_domain, tmp_path) as proc, RosProbe(ros_domain) as ros:
        logs = client_logs(ros)
        results = ros.set_parameters(NODE, {"fault.pressure_sensor": "noisy", "fault.pressure_noise_std": 1.0e7})
        assert all(r.successful for r in results), [r.reason for r in results]
        t0 = time.monotonic() + 0.1
        got = ros.wait_for(
            lambda: (v := [m.fluid_pressure for t, m in logs["pressure"] if t >= t0]) and len(v) >= 300 and v, 20.0, "300 noisy pressures"
        )
        assert min(got) >= 0.0 and max(got) <= full_scale, (min(got), max(got))
        assert min(got) == 0.0, "std 1e7 at ambient: about half the readings are at the bottom of the scale"
        assert proc.alive(), proc.stderr()

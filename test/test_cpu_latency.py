"""The PM QoS CPU latency request (cpu_latency.py): what it writes, how it fails, and (where
this process may write /dev/cpu_dma_latency) that the kernel keeps CPUs out of deep idle."""

from __future__ import annotations

import os
import struct
import time
from pathlib import Path

import pytest

from catapult_twin.twin.cpu_latency import DEVICE, NO_LIMIT_US, CpuLatencyRequest


def written(path: Path) -> list[int]:
    raw = path.read_bytes()
    return list(struct.unpack(f"={len(raw) // 4}i", raw))


def test_open_unconstrained_then_hold_and_drop_write_the_limit(tmp_path):
    dev = tmp_path / "cpu_dma_latency"
    dev.touch()
    req = CpuLatencyRequest(0, dev)
    assert req.available and not req.held
    assert req.status == "ready: 0 µs while the physics runs"
    req.hold()
    req.hold()  # already held: nothing more written
    assert req.held and req.status == "held: 0 µs"
    req.drop()
    req.drop()
    assert not req.held
    req.hold()
    req.close()
    req.hold()  # closed: nothing more written
    assert not req.available and not req.held and req.status == "closed"
    # PM_QOS_CPU_LATENCY_DEFAULT_VALUE is 2000 s = 2e9 µs: "no constraint"
    assert NO_LIMIT_US == 2000 * 1_000_000
    assert written(dev) == [NO_LIMIT_US, 0, NO_LIMIT_US, 0]


def test_a_limit_of_minus_one_never_opens_the_device(tmp_path):
    dev = tmp_path / "cpu_dma_latency"  # does not exist: opening it would fail
    req = CpuLatencyRequest(-1, dev)
    req.hold()
    assert not req.available and not req.held
    assert req.status == "off (cpu_latency_limit_us = -1)"
    assert not dev.exists()


def test_no_device_or_no_permission_leaves_it_unavailable_with_the_reason(tmp_path):
    missing = tmp_path / "no" / "cpu_dma_latency"
    req = CpuLatencyRequest(0, missing)
    req.hold()
    req.drop()
    assert not req.available and not req.held
    assert req.status == f"unavailable: {missing}: No such file or directory"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_failed_write_leaves_it_unavailable():
    req = CpuLatencyRequest(0, "/dev/full")  # every write: ENOSPC
    assert not req.available
    assert req.status == "unavailable: /dev/full: No space left on device"


def idle_usage() -> dict[str, tuple[int, int]]:
    """Per CPU: (entries into any cpuidle state, entries into the states that take time to leave,
    exit latency > 0 µs); empty without cpuidle."""
    out: dict[str, tuple[int, int]] = {}
    for state in Path("/sys/devices/system/cpu").glob("cpu[0-9]*/cpuidle/state[0-9]*"):
        try:
            usage, deep = int((state / "usage").read_text()), int((state / "latency").read_text()) > 0
        except (OSError, ValueError):
            continue
        cpu = state.parent.parent.name
        total, deep_total = out.get(cpu, (0, 0))
        out[cpu] = (total + usage, deep_total + (usage if deep else 0))
    return out


def deep_idle_entries() -> int | None:
    """Entries into cpuidle states that take time to leave (exit latency > 0 µs), all CPUs;
    None where no such state exists."""
    has_deep = False
    for latency in Path("/sys/devices/system/cpu").glob("cpu[0-9]*/cpuidle/state[0-9]*/latency"):
        try:
            has_deep |= int(latency.read_text()) > 0
        except (OSError, ValueError):
            continue
    return sum(deep for _, deep in idle_usage().values()) if has_deep else None


def wait_until_every_cpu_idled(since: dict[str, tuple[int, int]], times: int, timeout: float) -> dict[str, tuple[int, int]]:
    """Until every CPU has entered an idle state ``times`` more times than in ``since``; the counts then."""
    deadline = time.monotonic() + timeout
    while True:
        now = idle_usage()
        if all(now[cpu][0] - since[cpu][0] >= times for cpu in since):
            return now
        if time.monotonic() > deadline:
            raise AssertionError(f"not every CPU idled {times} times within {timeout} s: {since} -> {now}")
        time.sleep(0.01)  # idle on purpose: the CPUs may now enter their idle states


def wait_for_deep_idle(timeout: float) -> bool:
    before, deadline = deep_idle_entries(), time.monotonic() + timeout
    while time.monotonic() < deadline:
        time.sleep(0.05)  # idle on purpose: the CPUs may now enter their idle states
        if deep_idle_entries() > before:
            return True
    return False


@pytest.mark.skipif(not os.access(DEVICE, os.W_OK) or deep_idle_entries() is None, reason="needs a writable /dev/cpu_dma_latency and cpuidle states")
def test_the_kernel_keeps_cpus_out_of_deep_idle_while_held():
    if not wait_for_deep_idle(2.0):
        pytest.skip("no CPU entered a deep idle state in 2 s: another PM QoS request already forbids it")
    req = CpuLatencyRequest(0)
    try:
        req.hold()
        # a CPU already idling deeply leaves at its next wake-up; once every CPU has entered an
        # idle state again, every entry is under the request
        held = wait_until_every_cpu_idled(idle_usage(), 1, 5.0)
        # then 200 more idle entries on every CPU, none of them deep
        after = wait_until_every_cpu_idled(held, 200, 10.0)
        deep = {cpu: after[cpu][1] - held[cpu][1] for cpu in held}
        assert not any(deep.values()), f"deep idle entries while 0 µs was held: {deep}"
        req.drop()
        assert wait_for_deep_idle(2.0), "CPUs never idled deeply again after the request was dropped"
    finally:
        req.close()

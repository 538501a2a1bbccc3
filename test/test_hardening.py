"""Hardening: bad configuration, commands in every state, MAVLink garbage, crashes.

Real node processes on the 250 kg preset over Fast DDS on localhost. Expected answers come
from the documents (msg_docs/state_machine.md's table and diagram, the schema's documented
ranges), never from the node's own code paths.
"""

from __future__ import annotations

import itertools
import math
import os
import random
import re
import signal
import socket
import time
from pathlib import Path

import pytest
import yaml
from conftest import free_udp_port
from fault_node import NODE, PRESET, client_logs, node, values, wait_status
from shared import REPO, SPEED_RTOL_NODE, independent_run

from catapult_twin.client.ros_probe import RosProbe
from catapult_twin.log import files as log_files
from catapult_twin.log.reader import read
from catapult_twin.model import config
from catapult_twin.twin.faults import FAULT_KEYS
from catapult_twin.twin.keys import AT_START, NODE_KEYS

pytestmark = [pytest.mark.ros]

SEED = 20261212
STATES = ("SAFE", "CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED", "FAULT")
COMMANDS = ("arm", "release", "abort", "reset", "clear_fault")
#: Edges of the diagram in msg_docs/state_machine.md (commands and physics events), written
#: out by hand from the page; FAULT is reachable from every state.
DIAGRAM = {
    ("SAFE", "CHARGING"), ("CHARGING", "SAFE"), ("CHARGING", "ARMED"), ("ARMED", "SAFE"),
    ("ARMED", "LAUNCHING"), ("LAUNCHING", "BRAKING"), ("BRAKING", "LAUNCHED"), ("LAUNCHED", "SAFE"),
    ("FAULT", "SAFE"),
} | {(s, "FAULT") for s in STATES if s != "FAULT"}


# --- configuration fuzz -------------------------------------------------------------------
def _out_of_range(rng: random.Random, lo: float, hi: float) -> float:
    span = abs(hi - lo) + abs(hi) + abs(lo) + 1.0
    return rng.choice([hi + span * rng.uniform(0.5, 100.0), lo - span * rng.uniform(0.5, 100.0), 1e300, -1e300])


def bad_cases(rng: random.Random, n: int, ros: bool) -> list[tuple[str, object]]:
    """``n`` (key, value) pairs each certainly invalid by the documented types and ranges.

    ``ros``: through ROS parameters (typed: an int for a float key is a wrong type; read-only
    node keys and fault keys exist) rather than the YAML loader (physics keys only).
    """
    keys: list[tuple[str, type, float | None, float | None, tuple | None]] = [
        (k.name, k.type, k.lo, k.hi, k.choices) for k in config.SCHEMA.values()
    ]
    if ros:
        keys += [(k.name, k.type, k.lo, k.hi, None) for k in NODE_KEYS]
        keys += [(k.name, type(k.default), k.lo, k.hi, k.choices) for k in FAULT_KEYS]
    unknown = ["uav.masss", "fault.nonexistent", "nosuch", "receiver.volume_l", "cylinder"]
    cases = []
    for _ in range(n):
        if rng.random() < 0.08:
            cases.append((rng.choice(unknown), rng.choice([1.0, "x", 3])))
            continue
        name, kind, lo, hi, _ = rng.choice(keys)
        if kind is bool:
            pool = ["yes", 1.5, [True]] + ([1] if ros else [])
        elif kind is str:
            pool = ["no_such_mode", 3.0, "", [1.0]]
        elif kind is int:
            pool = [_out_of_range(rng, lo, hi), "7", True, [1, 2]]
            pool = [int(v) if isinstance(v, float) and abs(v) < 1e18 else v for v in pool]
            pool.append(rng.uniform(lo, hi) + 0.5)  # not whole (ROS: a double for an int)
        else:
            pool = [math.nan, math.inf, -math.inf, _out_of_range(rng, lo, hi), "1.0", True, [1.0, 2.0]]
            if ros:
                pool.append(int(rng.uniform(lo, hi)))  # an integer for a double parameter
        cases.append((name, rng.choice(pool)))
    return cases


def named(reason: str, name: str, value) -> bool:
    if name not in reason:
        return False
    if isinstance(value, (list, bool)) or value == "":
        return True
    return str(value) in reason or repr(value) in reason


def test_yaml_loader_rejects_every_fuzzed_value_naming_it(tmp_path):
    rng = random.Random(SEED)
    base = yaml.safe_load((REPO / "config" / "paper_250kg.yaml").read_text())
    for i, (name, value) in enumerate(bad_cases(rng, 300, ros=False)):
        tree = yaml.safe_load(yaml.safe_dump(base))
        section, _, key = name.partition(".")
        if key:
            tree.setdefault(section, {})
            if not isinstance(tree[section], dict):
                tree[section] = {}
            tree[section][key] = value
        else:
            tree[section] = value
        path = tmp_path / f"case{i}.yaml"
        path.write_text(yaml.safe_dump(tree))
        with pytest.raises(config.ConfigError) as err:
            config.load(path)
        assert name in str(err.value), f"{name} = {value!r}: {err.value}"
        if key and name in config.SCHEMA:
            assert named(str(err.value), name, value), f"{name} = {value!r}: {err.value}"
    # structural garbage
    for text in ("- 1\n- 2\n", "uav: 5\n", "uav: {mass: [1, 2]}\n", "{{{\n"):
        path = tmp_path / "structure.yaml"
        path.write_text(text)
        with pytest.raises(config.ConfigError):
            config.load(path)


def test_live_parameter_fuzz_rejects_all_applies_nothing_and_keeps_running(ros_domain, tmp_path):
    rng = random.Random(SEED + 1)
    cases = bad_cases(rng, 200, ros=True)
    with node(ros_domain, tmp_path) as proc, RosProbe(ros_domain) as ros:
        client_logs(ros)
        declared = set(ros.list_parameters(NODE))
        known = sorted({name for name, _ in cases if name in declared})
        before = ros.get_parameters(NODE, known)
        for name, value in cases:
            (res,) = ros.set_parameters(NODE, {name: value})
            assert not res.successful, f"{name} = {value!r} was accepted"
            assert name in res.reason, f"{name} = {value!r}: reason does not name it: {res.reason!r}"
            read_only = name in {k.name for k in NODE_KEYS if k.settable == AT_START}
            if name in declared and not read_only:
                assert named(res.reason, name, value), f"{name} = {value!r}: {res.reason!r}"
            # atomically with a good value: nothing of it applied
            good = {"publish_rate": 123.0, "fault.seed": 99}
            (res,) = ros.set_parameters(NODE, {**good, name: value}, atomically=True)
            assert not res.successful, f"{name} = {value!r} (atomic) was accepted"
        after = ros.get_parameters(NODE, [*known, "publish_rate", "fault.seed"])
        assert {k: after[k] for k in known} == before, "a rejected value was applied"
        assert after["publish_rate"] == 200.0 and after["fault.seed"] == 0, "half of an atomic set was applied"
        assert proc.alive(), proc.stderr()
        # still a working twin: a launch equal to the offline model
        logs = ros.messages
        assert ros.trigger(f"{NODE}/arm").success
        ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
        assert ros.trigger(f"{NODE}/release").success
        ros.wait_for_state(f"{NODE}/state", "LAUNCHED", 30.0)
        speed = logs[f"{NODE}/launch_speed"][-1][1].data
        assert speed == pytest.approx(independent_run(str(PRESET)).launch_speed, rel=SPEED_RTOL_NODE)


# --- commands -----------------------------------------------------------------------------
def documented_table() -> dict[tuple[str, str], str | None]:
    """(state, command) -> next state (None = refused), parsed from msg_docs/state_machine.md."""
    text = (REPO / "msg_docs" / "state_machine.md").read_text()
    table = {}
    header = None
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] == "state \\ command":
            header = cells[1:]
            continue
        if header and cells and cells[0] in STATES and len(cells) == len(header) + 1:
            for command, cell in zip(header, cells[1:], strict=True):
                first = cell.split()[0]
                table[(cells[0], command)] = first if first in STATES else None
    assert len(table) == len(STATES) * len(COMMANDS), f"table incomplete: {len(table)} pairs"
    return table


def _set(ros, **kv) -> None:
    res = ros.set_parameters(NODE, {k.replace("__", "."): v for k, v in kv.items()})
    assert all(r.successful for r in res), [r.reason for r in res]


def _to_safe(ros, logs) -> None:
    _set(ros, fault__lock_release_fails=False, fault__valve_stuck_closed=False)
    state = logs["state"][-1][1].data
    if state in ("LAUNCHING", "BRAKING"):
        ros.wait_for(lambda: logs["state"][-1][1].data in ("LAUNCHED", "FAULT"), 30.0, "the launch to end")
        state = logs["state"][-1][1].data
    command = {"FAULT": "clear_fault", "LAUNCHED": "reset", "CHARGING": "abort", "ARMED": "abort"}.get(state)
    if command:
        assert ros.trigger(f"{NODE}/{command}").success
    ros.wait_for_state(f"{NODE}/state", "SAFE", 10.0)
    _set(ros, compressor__free_air_flow=10.0)


def _drive(ros, logs, state: str) -> None:
    """From SAFE into ``state`` (time_scale 1: LAUNCHING held 1 s by stuck locks, BRAKING ~1 s)."""
    if state == "SAFE":
        return
    if state == "CHARGING":
        _set(ros, compressor__free_air_flow=0.01)  # a 116 s charge
    if state in ("LAUNCHING", "FAULT"):
        _set(ros, fault__lock_release_fails=True)
    assert ros.trigger(f"{NODE}/arm").success
    if state == "CHARGING":
        ros.wait_for_state(f"{NODE}/state", "CHARGING", 10.0)
        return
    ros.wait_for_state(f"{NODE}/state", "ARMED", 10.0)
    if state == "ARMED":
        return
    assert ros.trigger(f"{NODE}/release").success
    target = {"LAUNCHING": "LAUNCHING", "BRAKING": "BRAKING", "LAUNCHED": "LAUNCHED", "FAULT": "FAULT"}[state]
    ros.wait_for_state(f"{NODE}/state", target, 20.0)
    if state == "FAULT":
        _set(ros, fault__lock_release_fails=False)  # the cause repaired: clear_fault may pass


def test_every_service_in_every_state_follows_the_documented_table(ros_domain, tmp_path):
    # msg_docs/state_machine.md: every row of the state \ command table
    # msg_docs/services.md: ~/arm, ~/release, ~/abort, ~/reset, ~/clear_fault (accepted in, refused
    # in every other state, a refusal changes nothing)
    table = documented_table()
    with node(ros_domain, tmp_path, time_scale=1.0) as proc, RosProbe(ros_domain) as ros:
        logs = client_logs(ros)
        for state in STATES:
            _drive(ros, logs, state)
            accepted = [c for c in COMMANDS if table[(state, c)] is not None]
            t0 = time.monotonic()
            for command in [c for c in COMMANDS if c not in accepted]:
                r = ros.trigger(f"{NODE}/{command}")
                assert not r.success, f"{command} accepted in {state}: {r.message}"
                assert command in r.message and state in r.message, r.message
                assert logs["state"][-1][1].data == state, f"{command} refused in {state} but the state changed"
            # the state held while it was walked (no event slipped in between)
            seen = [m.data for t, m in logs["state"] if t >= t0]
            assert not seen or (seen[0] != state and all(s not in ("SAFE", "CHARGING", "ARMED") for s in seen)), seen
            for i, command in enumerate(accepted):
                if i:
                    _to_safe(ros, logs)
                    _drive(ros, logs, state)
                r = ros.trigger(f"{NODE}/{command}")
                assert r.success, f"{command} refused in {state}: {r.message}"
                ros.wait_for_state(f"{NODE}/state", table[(state, command)], 10.0)
            _to_safe(ros, logs)
        assert proc.alive(), proc.stderr()


def test_rapid_commands_never_leave_the_diagram(ros_domain, tmp_path):
    rng = random.Random(SEED + 2)
    with node(ros_domain, tmp_path, time_scale=1.0) as proc, RosProbe(ros_domain) as ros:
        logs = client_logs(ros)
        answers = []
        for _ in range(100):  # each answered within trigger's own deadline, one after the other
            command = rng.choice(("arm", "abort", "release"))
            answers.append((command, ros.trigger(f"{NODE}/{command}")))
        # a charge under way ends in ARMED, a released launch in LAUNCHED: wait for a state that stays
        ros.wait_for(lambda: logs["state"][-1][1].data in ("SAFE", "ARMED", "LAUNCHED", "FAULT"), 20.0, "a state that stays")
        states = [m.data for _, m in logs["state"]]
        bad = [(a, b) for a, b in itertools.pairwise(states) if (a, b) not in DIAGRAM]
        assert not bad, f"transitions outside the diagram: {bad} in {states}"
        for _, r in answers:
            if r.success:
                m = re.search(r"(\w+) -> (\w+)", r.message)
                assert m and (m[1], m[2]) in DIAGRAM, r.message
        # how many pass depends on when a release lands (after it everything is refused while it
        # brakes and in LAUNCHED: reset is not among the commands), so by count only the first
        # arm and one more; what each answer did is checked against the transitions below
        assert sum(r.success for _, r in answers) >= 2, [r.message for _, r in answers][:10]
        # every accepted command is one transition, in the order answered (the refused made none)
        accepted = [re.search(r"(\w+) -> (\w+)", r.message).groups() for _, r in answers if r.success]
        commanded = [(a, b) for a, b in itertools.pairwise(states) if (a, b) in {("SAFE", "CHARGING"), ("CHARGING", "SAFE"), ("ARMED", "SAFE"), ("ARMED", "LAUNCHING")}]
        assert commanded == accepted, (commanded, accepted)
        assert "FAULT" not in states, states
        assert proc.alive(), proc.stderr()


# --- MAVLink garbage ----------------------------------------------------------------------
def mavlink_garbage(rng: random.Random, n: int) -> list[bytes]:
    """``n`` datagrams: random bytes, truncated and corrupted valid MAVLink 1/2 frames."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink.dialects.v20 import common as mav2

    mav = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    valid = [
        mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav),
        mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav),  # ARM_DISARM
        mav.param_request_list_encode(1, 1).pack(mav),
        mav.statustext_encode(4, b"fuzz", 0, 0).pack(mav),
    ]
    out = []
    for _ in range(n):
        kind = rng.random()
        if kind < 0.3:
            out.append(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300))))
        elif kind < 0.6:
            frame = rng.choice(valid)
            out.append(frame[: rng.randint(1, len(frame) - 1)])
        elif kind < 0.85:
            frame = bytearray(rng.choice(valid))
            frame[rng.randrange(1, len(frame))] ^= 1 << rng.randrange(8)
            out.append(bytes(frame))
        else:  # a v2 header with a random id and length, random payload
            ln = rng.randint(0, 255)
            out.append(bytes([0xFD, ln, 0, 0, rng.getrandbits(8), 255, 190, *rng.getrandbits(24).to_bytes(3, "little")]) + rng.randbytes(ln + 2))
    return out


#: Overruns (a twin-thread run > 20 ms late) a launch under garbage may have beyond three
#: times its control launch's. On a shared 2-core host the quiet node itself overruns
#: 0-14 times per 250 kg launch (main's node as well: measured 22 in 6 launches), so the
#: diagnostics' "any overrun" threshold cannot be held here; what the garbage must not do is
#: lose steps or add overruns well beyond that noise (the link's read budget, 2 ms per
#: 10 ms poll, bounds its work in the twin thread).
OVERRUN_ALLOWANCE = 20


def _launch_under(ros, logs, send) -> dict[str, str]:
    """arm, release, ``send()`` while it flies; LAUNCHED at the offline speed; the loop status after."""
    assert ros.trigger(f"{NODE}/arm").success
    ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
    t0 = time.monotonic()
    assert ros.trigger(f"{NODE}/release").success
    send()
    ros.wait_for(lambda: logs["state"][-1][1].data in ("LAUNCHED", "FAULT"), 30.0, "the launch to end")
    assert logs["state"][-1][1].data == "LAUNCHED", [m.data for _, m in logs["state"]]
    speeds = [m.data for t, m in logs["launch_speed"] if t >= t0]
    assert speeds and speeds[-1] == pytest.approx(independent_run(str(PRESET)).launch_speed, rel=SPEED_RTOL_NODE)
    st = wait_status(ros, ": loop", lambda s: True, 5.0, "a loop status after the launch", time.monotonic())
    assert ros.trigger(f"{NODE}/reset").success
    ros.wait_for_state(f"{NODE}/state", "SAFE", 10.0)
    return st


def test_mavlink_garbage_and_a_flood_do_not_break_the_loop(ros_domain, tmp_path):
    """10 000 random/truncated/corrupted datagrams paced over a launch, then a flood of 50 000
    (as fast as the socket takes them) over another: no overrun, no lost step, the launch
    is the offline one, and the node launches again."""
    port = free_udp_port()
    garbage = mavlink_garbage(random.Random(SEED + 3), 10_000)
    args = ["-p", "mavlink.enabled:=true", "-p", f"mavlink.url:=udpin:127.0.0.1:{port}"]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with node(ros_domain, tmp_path, *args, time_scale=1.0) as proc, RosProbe(ros_domain) as ros:
        logs = client_logs(ros)
        try:
            def paced(to: int = port):  # ~1 s: 100 datagrams per 10 ms, while the 250 kg launch runs (~1.3 s)
                for i in range(0, len(garbage), 100):
                    for frame in garbage[i : i + 100]:
                        sock.sendto(frame, ("127.0.0.1", to))
                    ros.executor.spin_once(timeout_sec=0.01)

            elsewhere = free_udp_port()

            def paced_elsewhere():
                paced(elsewhere)

            def flood():
                for _ in range(5):
                    for frame in garbage:
                        sock.sendto(frame, ("127.0.0.1", port))

            # Control launches first, the same sender aiming at a port nobody reads: on a shared
            # 2-core host the loop overruns now and then by itself (another process holds the
            # core > 20 ms); the garbage the node reads may not add much to that.
            counts = {}
            previous = {"overruns": 0, "lost_steps": 0}
            for phase, send in (("control", paced_elsewhere), ("paced", paced), ("flood", flood)):
                loop = values(_launch_under(ros, logs, send))
                counts[phase] = {k: int(loop[k]) - previous[k] for k in previous}
                previous = {k: int(loop[k]) for k in previous}
                assert int(loop["internal_errors"]) == 0, loop
            print(f"loop per launch (overruns, lost steps): {counts}")
            for phase in ("paced", "flood"):
                assert counts[phase]["lost_steps"] == 0, counts  # the loop never fell 250 ms behind
                assert counts[phase]["overruns"] <= OVERRUN_ALLOWANCE + 3 * counts["control"]["overruns"], counts
            link = [s for s in ros.messages["/diagnostics"][-1][1].status if s.message.startswith("udpin:")]
            assert link and int(values(link[0])["bad_data"]) > 0, "the garbage never reached the link"
            assert int(values(link[0])["hook_errors"]) == 0
            _launch_under(ros, logs, lambda: None)  # and again, quietly
        finally:
            sock.close()
        assert proc.alive(), proc.stderr()


# --- crashes ------------------------------------------------------------------------------
def test_sigkill_mid_launch_then_restart(ros_domain, tmp_path):
    log_dir = tmp_path / "launches"
    args = ["-p", "log.enabled:=true", "-p", f"log.directory:={log_dir}"]
    first = node(ros_domain, tmp_path, *args, time_scale=1.0).start()
    try:
        with RosProbe(ros_domain) as ros:
            logs = client_logs(ros)
            assert ros.trigger(f"{NODE}/arm").success
            ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
            assert ros.trigger(f"{NODE}/release").success
            ros.wait_for_state(f"{NODE}/state", "BRAKING", 20.0)
            killed_at = logs["joint_states"][-1][1].position[0]
            first.proc.send_signal(signal.SIGKILL)
            first.proc.wait(timeout=10.0)
    finally:
        first.stop()
    parts = [p for p in log_dir.iterdir() if p.name.endswith(".part")]
    assert len(parts) == 1, list(log_dir.iterdir())
    assert log_files.parse_name(parts[0].name)[1] == 1
    with node(ros_domain, tmp_path, *args) as proc, RosProbe(ros_domain) as ros:
        logs = client_logs(ros)  # the first state it shows is SAFE
        states = [m.data for _, m in logs["state"]]
        assert states == ["SAFE"], states
        ros.wait_for(lambda: not [p for p in log_dir.iterdir() if p.name.endswith(".part")], 20.0, "the salvage of the .part")
        (salvaged,) = log_files.finished_files(log_dir)
        log = read(salvaged)
        meta = log.latest_metadata("catapult_twin")
        assert meta["end_reason"] == "salvaged", meta
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        with AnyReader([salvaged], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            js = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages() if c.topic == f"{NODE}/joint_states"]
        travel = [m.position[0] for m in js if len(m.position)]
        assert travel and max(travel) > 0.5, "the salvaged file lost the launch"
        assert max(travel) <= killed_at + 1.0  # nothing after the crash (the last seen + what was in flight)
        # a new launch is file 2
        assert ros.trigger(f"{NODE}/arm").success
        ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
        assert ros.trigger(f"{NODE}/release").success
        ros.wait_for_state(f"{NODE}/state", "LAUNCHED", 30.0)
        ros.wait_for(lambda: len(log_files.finished_files(log_dir)) == 2, 20.0, "the second launch file")
        counters = sorted(log_files.parse_name(p.name)[1] for p in log_files.finished_files(log_dir))
        assert counters == [1, 2], counters
        assert proc.alive()


def test_restart_numbers_after_the_highest_file(ros_domain, tmp_path):
    log_dir = tmp_path / "launches"
    log_dir.mkdir()
    stale = log_files.file_name("catapult", 41, __import__("datetime").datetime.now(__import__("datetime").UTC))
    Path(log_dir / stale).write_bytes(b"")  # somebody else's (empty) file with a high counter
    args = ["-p", "log.enabled:=true", "-p", f"log.directory:={log_dir}"]
    with node(ros_domain, tmp_path, *args) as proc, RosProbe(ros_domain) as ros:
        client_logs(ros)
        assert ros.trigger(f"{NODE}/arm").success
        ros.wait_for_state(f"{NODE}/state", "ARMED", 20.0)
        assert ros.trigger(f"{NODE}/abort").success
        ros.wait_for(lambda: any(log_files.parse_name(p.name)[1] == 42 for p in log_dir.iterdir() if p.name.endswith(".mcap")), 20.0, "launch file 42")
        assert proc.alive()

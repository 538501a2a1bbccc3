"""The launch state machine against the issue's rules, written out here independently."""

from __future__ import annotations

import itertools

import pytest

from catapult_twin.plugin_api.events import COMMANDS
from catapult_twin.twin.state_machine import (
    ARMED,
    BRAKING,
    CHARGING,
    FAULT,
    LAUNCHED,
    LAUNCHING,
    SAFE,
    STATES,
    StateMachine,
)

# The issue: arm from SAFE (-> CHARGING), release only from ARMED, abort from CHARGING/ARMED
# vents to SAFE, reset from LAUNCHED to SAFE; clear_fault leaves FAULT to SAFE.
ACCEPTED = {
    (SAFE, "arm"): CHARGING,
    (ARMED, "release"): LAUNCHING,
    (CHARGING, "abort"): SAFE,
    (ARMED, "abort"): SAFE,
    (LAUNCHED, "reset"): SAFE,
    (FAULT, "clear_fault"): SAFE,
}


def machine_in(state: str) -> StateMachine:
    """A machine driven into ``state`` through legal commands and events only."""
    sm = StateMachine()
    path = {
        SAFE: [],
        CHARGING: [("c", "arm")],
        ARMED: [("c", "arm"), ("e", "charged")],
        LAUNCHING: [("c", "arm"), ("e", "charged"), ("c", "release")],
        BRAKING: [("c", "arm"), ("e", "charged"), ("c", "release"), ("e", "separated")],
        LAUNCHED: [("c", "arm"), ("e", "charged"), ("c", "release"), ("e", "separated"), ("e", "settled")],
        FAULT: [("f", "end stop")],
    }[state]
    for kind, what in path:
        if kind == "c":
            assert sm.command(what).accepted
        elif kind == "e":
            assert sm.event(what)
        else:
            assert sm.fault(what)
    assert sm.state == state
    return sm


def test_full_launch_sequence_reports_each_transition():
    seen = []
    sm = StateMachine(on_change=lambda t: seen.append((t.previous, t.state)))
    assert sm.state == SAFE
    assert sm.command("arm").accepted
    assert sm.event("charged")
    assert sm.command("release").accepted
    assert sm.event("separated")
    assert sm.event("settled")
    assert sm.command("reset").accepted
    assert seen == [
        (SAFE, CHARGING),
        (CHARGING, ARMED),
        (ARMED, LAUNCHING),
        (LAUNCHING, BRAKING),
        (BRAKING, LAUNCHED),
        (LAUNCHED, SAFE),
    ]


@pytest.mark.parametrize(("state", "command"), list(itertools.product(STATES, COMMANDS)))
def test_command_table(state, command):
    sm = machine_in(state)
    changes = []
    sm._on_change = changes.append  # count transitions from here on
    result = sm.command(command)
    if (state, command) in ACCEPTED:
        assert result.accepted, result.message
        assert sm.state == ACCEPTED[(state, command)]
        assert len(changes) == 1
    else:
        assert not result.accepted
        assert sm.state == state, "a refused command must change nothing"
        assert changes == []
        assert command in result.message and state in result.message, result.message
        # Only arming (or releasing) while the charge is in progress is a "try later".
        assert result.retry_later == (state == CHARGING and command in ("arm", "release"))


def test_arm_while_charging_is_retry_later():
    sm = machine_in(CHARGING)
    result = sm.command("arm")
    assert not result.accepted and result.retry_later


def test_guard_refusal_changes_nothing_and_carries_reason():
    sm = StateMachine()
    result = sm.command("arm", guard=lambda: "predicted peak 12.3 g above uav.max_accel_g = 10 g")
    assert not result.accepted
    assert "12.3 g" in result.message
    assert not result.retry_later
    assert sm.state == SAFE


def test_guard_not_called_when_table_refuses():
    sm = machine_in(ARMED)
    called = []
    result = sm.command("arm", guard=lambda: called.append(1))
    assert not result.accepted and called == []


def test_unknown_command_refused():
    sm = StateMachine()
    result = sm.command("launch_now")
    assert not result.accepted and "launch_now" in result.message and sm.state == SAFE


@pytest.mark.parametrize("state", STATES)
def test_events_apply_only_in_their_state(state):
    expected = {(CHARGING, "charged"): ARMED, (LAUNCHING, "separated"): BRAKING, (BRAKING, "settled"): LAUNCHED}
    for event in ("charged", "separated", "settled"):
        sm = machine_in(state)
        changed = sm.event(event)
        assert changed == ((state, event) in expected)
        assert sm.state == expected.get((state, event), state)


@pytest.mark.parametrize("state", STATES)
def test_fault_from_anywhere(state):
    sm = machine_in(state)
    assert sm.fault("end stop") == (state != FAULT)
    assert sm.state == FAULT


def test_abort_refusal_says_why_in_each_state():
    """Each state that refuses abort gives its own reason, with what to do."""
    expected = {
        SAFE: "nothing to abort",
        LAUNCHING: "cannot be recalled",
        BRAKING: "braking",
        LAUNCHED: "reset",
        FAULT: "clear_fault",
    }
    messages = {}
    for state, fragment in expected.items():
        result = machine_in(state).command("abort")
        assert not result.accepted
        assert result.message.startswith(f"abort refused in {state}: abort is accepted only in CHARGING or ARMED ("), result.message
        assert fragment in result.message, result.message
        messages[state] = result.message
    assert "recalled" not in messages[SAFE] and "recalled" not in messages[LAUNCHED], messages
    assert len(set(messages.values())) == len(messages), "two states give the same reason"


def test_every_command_has_its_service_and_the_states_are_the_documented_ones():
    from catapult_twin.plugin_api.events import COMMANDS, STATES
    from catapult_twin.topics.table import SERVICES

    # msg_docs/services.md: one Trigger service per command, ~/<command>
    assert {f"~/{c}": c for c in COMMANDS} == SERVICES
    # msg_docs/state_machine.md, in the order of a launch
    assert STATES == ("SAFE", "CHARGING", "ARMED", "LAUNCHING", "BRAKING", "LAUNCHED", "FAULT")

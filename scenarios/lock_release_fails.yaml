# The trolley locks do not open: release is accepted, nothing moves, FAULT after the 1 s
# (twin time) lock timeout. clear_fault is refused until the lock is repaired.
name: lock release fails
start: {time_scale: 10.0, charge: instant}
steps:
  - fault: {fault.lock_release_fails: true}
  - expect: {diagnostics: {faults.level: WARN, faults.message: "trolley locks fail to release"}}
  - call: arm
  - wait: {state: ARMED, within: 5}
  - call: release
  - expect: {state: FAULT, within: 2}
  - expect: {launch_speed: none, within: 1}
  - expect: {diagnostics: {faults.cause: fault.lock_release_fails, faults.level: ERROR}, within: 3}
  - call: {command: clear_fault, expect: refused, message: "the cause is still present"}
  - fault: {lock_release_fails: false}
  - call: clear_fault
  - expect: {state: SAFE, within: 2}

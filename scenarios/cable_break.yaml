# The cable parts at 2 m of trolley travel: no launch speed, no report, FAULT with the cause
# named; clear_fault only after the cable is "replaced" (the fault switched off).
name: cable break
start: {time_scale: 10.0, charge: instant}
steps:
  - fault: {fault.cable_break_at: 2.0}
  - call: arm
  - wait: {state: ARMED, within: 5}
  - call: release
  - expect: {state: FAULT, within: 3}
  - expect: {launch_speed: none, within: 1}
  - expect: {diagnostics: {faults.cause: fault.cable_break_at, faults.message: "cable_break: cable parted at 2.000 m"}, within: 3}
  - call: {command: clear_fault, expect: refused}
  - fault: {fault.cable_break_at: 0.0}
  - call: clear_fault
  - expect: {state: SAFE, within: 2}

# The compressor's real time (charge.instant off): 111 s of twin time to 0.70 MPa gauge,
# 11 s of wall time at time_scale 10. Abort half a second into it: the dump valve vents to
# ambient at once and the twin is SAFE again; a release meanwhile is refused (retry later).
name: abort during the charge
start: {time_scale: 10.0, charge: real}
steps:
  - call: arm
  - wait: {state: CHARGING, within: 2}
  - sleep: 0.5
  - call: {command: release, expect: refused, message: "release refused in CHARGING"}
  - expect: {state: CHARGING}
  - call: abort
  - expect: {state: SAFE, within: 2}
  - expect: {diagnostics: {state.pressure_gauge: "0.0", state.state: SAFE}, within: 3}

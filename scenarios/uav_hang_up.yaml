# The UAV does not leave the trolley and is braked with it: never BRAKING, no launch speed,
# FAULT once trolley and UAV have settled together.
name: UAV hang-up
start: {time_scale: 10.0, charge: instant}
steps:
  - fault: {fault.uav_hang_up: true}
  - call: arm
  - wait: {state: ARMED, within: 5}
  - call: release
  - expect: {state: FAULT, within: 20}
  - expect: {launch_speed: none, within: 1}
  - expect: {diagnostics: {faults.cause: fault.uav_hang_up, faults.message: "the UAV did not leave the trolley"}, within: 3}
  - fault: {fault.uav_hang_up: false}
  - call: clear_fault
  - expect: {state: SAFE, within: 2}

# A nominal launch of the default preset (the paper's 50 kg UAV at 0.70 MPa gauge) through the
# ROS services: arm, ARMED, release, the launch speed and report, LAUNCHED, reset to SAFE.
# Expected values: the offline model (`catapult-twin simulate --json`); times are wall seconds.
name: nominal launch
description: arm, release, launch speed and report as the offline model says, reset
start: {time_scale: 10.0, charge: instant}
steps:
  - expect: {state: SAFE}
  - call: arm
  - expect: {prediction: {accepted: true, launch_speed: [17.52, 0.05]}}
  - wait: {state: ARMED, within: 5}
  - call: release
  - expect: {launch_speed: [17.52, 0.05], within: 5}
  - expect: {state: LAUNCHED, within: 15}
  - expect: {report: {launch_speed: [17.52, 0.05], peak_launch_accel_g: [5.42, 0.05], speed_margin: [1.122, 0.005], outcome: settled}}
  - call: reset
  - expect: {state: SAFE, within: 2}

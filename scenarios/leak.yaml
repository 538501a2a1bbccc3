# A worn piston seal: 0.5 mm radial gap. Air leaks past the piston, the launch is slower and
# the report counts the leaked air (the offline model with cylinder.piston_gap = 0.0005).
name: piston seal leak
start: {time_scale: 10.0, charge: instant}
steps:
  - fault: {fault.piston_gap: 0.0005}
  - expect: {diagnostics: {faults.message: "worn piston seal: 0.50 mm radial gap"}}
  - call: arm
  - expect: {prediction: {accepted: true, launch_speed: [16.28, 0.05]}}
  - wait: {state: ARMED, within: 5}
  - call: release
  - expect: {launch_speed: [16.28, 0.05], within: 5}
  - expect: {state: LAUNCHED, within: 20}
  - expect: {report: {leaked_air_mass: [0.274, 0.005]}}
  - call: reset
  - fault: {fault.piston_gap: 0.0}

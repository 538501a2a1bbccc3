# A worn piston seal: 0.5 mm radial gap. Air leaks past the piston, the launch is slower and
# the report counts the leaked air.
# Expected numbers: by the independent derivation (test/independent.py, DOP853 at rtol 1e-11,
# written from the model's equations, not from the twin's code) or by hand; test/test_scenarios.py
# recomputes each from the parameters the steps set; times are wall seconds.
# With cylinder.piston_gap = 0.0005 m (the piston-gap leak): launch speed 16.280 m/s,
# leaked air 0.2735 kg to the settled sample (1 ms grid), both by independent.py; the margin
# 16.280 / 15.606 = 1.0432 by hand.
# At 16.28 m/s the default UAV (lift-off speed 15.61 m/s) has a speed margin of 1.04: below
# the default uav.min_speed_margin 1.1, arm is refused until the margin is lowered.
name: piston seal leak
start: {time_scale: 10.0, charge: instant}
steps:
  - fault: {fault.piston_gap: 0.0005}
  - expect: {diagnostics: {faults.message: "worn piston seal: 0.50 mm radial gap"}}
  - call: {command: arm, expect: refused, message: "is below uav.min_speed_margin = 1.1"}
  - expect: {prediction: {accepted: false, speed_margin: [1.043, 0.005]}}
  - set: {uav.min_speed_margin: 1.0}
  - call: arm
  - expect: {prediction: {accepted: true, launch_speed: [16.28, 0.05]}}
  - wait: {state: ARMED, within: 5}
  - call: release
  - expect: {launch_speed: [16.28, 0.05], within: 5}
  - expect: {state: LAUNCHED, within: 20}
  - expect: {report: {leaked_air_mass: [0.274, 0.005]}}
  - call: reset
  - fault: {fault.piston_gap: 0.0}
  - set: {uav.min_speed_margin: 1.1}

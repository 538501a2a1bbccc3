# The UAV tolerates only 3 g; the default launch peaks at 5.4 g, so arm is refused by the
# prediction and nothing changes: the twin stays SAFE, vented.
# Expected numbers: by the independent derivation (test/independent.py, DOP853 at rtol 1e-11,
# written from the model's equations, not from the twin's code) or by hand; test/test_scenarios.py
# recomputes each from the parameters the steps set; times are wall seconds.
# The 5.416 g peak: at release, by hand (see nominal_launch.yaml) and by independent.py.
name: arm refused for over-g
start: {time_scale: 10.0, charge: instant}
steps:
  - set: {uav.max_accel_g: 3.0}
  - call: {command: arm, expect: refused, message: "exceeds uav.max_accel_g = 3 g"}
  - expect: {prediction: {accepted: false, peak_launch_accel_g: [5.42, 0.05], message: "arm refused"}}
  - expect: {state: SAFE}
  - expect: {diagnostics: {state.pressure_gauge: "0.0"}}
  - set: {uav.max_accel_g: 10.0}
  - call: arm
  - wait: {state: ARMED, within: 5}
  - call: abort
  - expect: {state: SAFE, within: 2}

# The peaks of the default preset (the paper's 50 kg UAV at 0.70 MPa gauge, no piston mass) in
# the launch report: what a ground station shows the operator after a launch.
# Expected numbers: by the independent derivation (test/independent.py, DOP853 at rtol 1e-11,
# written from the model's equations, not from the twin's code) or by hand; test/test_scenarios.py
# recomputes each from the parameters the steps set; times are wall seconds.
# Each peak on the twin's 1 ms sampling grid, from independent.py's samples on that grid to the
# settling window's end: peak launch acceleration 5.4157 g (at release; by hand as in
# nominal_launch.yaml), trolley deceleration 176.898 m/s^2 (braking, when the gas spring stops
# the trolley), piston acceleration 1033.86 m/s^2 (just before separation), cable tension
# 3092.5 N (at release, by hand: the gas force F_p, no piston mass to accelerate), lowest gas
# temperature 251.512 K (the adiabat T0 (V0 / V)^0.4 at the largest gas volume, trolley over the
# pulley; by hand 251.51 K).
name: peaks of a 50 kg launch
start: {time_scale: 10.0, charge: instant}
steps:
  - call: arm
  - expect: {prediction: {accepted: true, peak_launch_accel_g: [5.416, 0.002]}}
  - wait: {state: ARMED, within: 5}
  - call: release
  - expect: {state: LAUNCHED, within: 15}
  - expect: {report: {peak_launch_accel_g: [5.416, 0.002], peak_trolley_decel: [176.9, 0.2], peak_piston_accel: [1033.9, 0.2], peak_cable_tension: [3092.5, 0.2], min_temperature: [251.51, 0.02], outcome: settled}}
  - call: reset
  - expect: {state: SAFE, within: 2}

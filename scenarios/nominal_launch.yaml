# A nominal launch of the default preset (the paper's 50 kg UAV at 0.70 MPa gauge) through the
# ROS services: arm, ARMED, release, the launch speed and report, LAUNCHED, reset to SAFE.
# Expected numbers: by the independent derivation (test/independent.py, DOP853 at rtol 1e-11,
# written from the model's equations, not from the twin's code) or by hand; test/test_scenarios.py
# recomputes each from the parameters the steps set; times are wall seconds.
# Launch speed 17.515 m/s (independent.py); peak 5.416 g at release (by hand: (F_p sin(beta) +
# thrust - (M + m) g sin(phi)) / (M + m), M + m = UAV + trolley, F_p = 0.70 MPa x pi 0.075^2 / 4 = 3092.5 N); speed margin
# 17.515 / 15.606 = 1.1223, the lift-off speed sqrt(2 M g cos(phi) / (rho S C_y)) by hand.
name: nominal launch
description: arm, release, launch speed and report as derived independently, reset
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

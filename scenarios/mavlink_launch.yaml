# The same launch driven the way a ground station does it: MAVLink ARM_DISARM (param1 = 1)
# arms, NAV_TAKEOFF releases; a second arm while ARMED is denied.
# Expected numbers: by the independent derivation (test/independent.py, DOP853 at rtol 1e-11,
# written from the model's equations, not from the twin's code) or by hand; test/test_scenarios.py
# recomputes each from the parameters the steps set; times are wall seconds.
# The launch speed 17.515 m/s of the default preset: independent.py (see nominal_launch.yaml).
name: launch over MAVLink
start: {time_scale: 10.0, charge: instant}
steps:
  - mavlink: {command: MAV_CMD_COMPONENT_ARM_DISARM, param1: 1}
  - wait: {state: ARMED, within: 5}
  - mavlink: {command: MAV_CMD_COMPONENT_ARM_DISARM, param1: 1, result: MAV_RESULT_DENIED}
  - mavlink: {command: MAV_CMD_NAV_TAKEOFF}
  - expect: {launch_speed: [17.52, 0.05], within: 5}
  - expect: {state: LAUNCHED, within: 15}
  - call: reset

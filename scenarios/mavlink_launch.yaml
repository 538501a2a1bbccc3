# The same launch driven the way a ground station does it: MAVLink ARM_DISARM (param1 = 1)
# arms, NAV_TAKEOFF releases; a second arm while ARMED is denied.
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

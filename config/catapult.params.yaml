# ROS 2 parameters of the `catapult` node: the default preset, the paper's 50 kg case
# (same values as config/paper_50kg.yaml; test/test_params_file.py checks they agree).
# Every key: msg_docs/parameters.md.  Use: --ros-args --params-file config/catapult.params.yaml
/**:
  ros__parameters:
    uav:
      mass: 50.0   # kg
      wing_area: 3.8   # m^2
      lift_coefficient: 0.865
      lift_to_drag: 3.0
      static_thrust_ratio: 0.2
      propeller_rpm: 6000.0   # rpm
      propeller_diameter: 0.0   # m
      cd0: 0.033   # - (fly-out polar: zero-lift drag)
      induced_drag: 0.049   # - (fly-out polar: k in C_D = C_D0 + k C_L^2)
      max_lift_coefficient: 1.3   # - (fly-out stall limit C_L,max)
      max_accel_g: 10.0   # g (node: arm refuses a predicted peak above this)
      min_speed_margin: 1.1   # - (node: arm refuses a predicted launch speed / lift-off speed below this)
      min_launch_speed: 0.0   # m/s (node: arm refuses a predicted launch speed below this; 0 = off)
      check_flyout: false   # node: arm flies the predicted launch out (docs/model.md §15)
      min_flyout_height: 0.0   # m (node, with check_flyout: the least height of that climb-out above the separation point)
    trolley:
      mass: 10.0   # kg
      start_distance: 4.5   # m
      attach_height: 0.3   # m
      roller_friction: 0.03
    pulley:
      diameter: 0.15   # m
      bearing_friction: 0.002
    cylinder:
      bore: 0.075   # m
      dead_length: 0.05   # m
      stroke: 4.4   # m
      piston_gap: 0.0   # m
      piston_mass: 0.0   # kg
      piston_length: 0.05   # m
      labyrinth_grooves: 0
      groove_width: 0.002   # m
    receiver:
      volume: 0.04   # m^3
      charge_pressure_gauge: 700000.0   # Pa
      max_pressure_gauge: 3000000.0   # Pa
    launcher:
      elevation_deg: 0.0   # deg
      azimuth_deg: 353.0   # deg, true heading of the guides (ArduPilot SITL's CMAC runway heading)
    environment:
      ambient_pressure: 101325.0   # Pa
      air_density: 1.225   # kg/m^3
      temperature: 293.15   # K
    solver:
      dt: 0.001   # s
      t_max: 30.0   # s
      method: rk4
      separation: contact
      geometry: exact
    flyout:
      duration: 0.0   # s (0 = off: no climb-out after separation)
      climb_angle_deg: 2.0   # deg (commanded flight-path angle)
      response_time: 1.0   # s (climb law time constant)
      check_time: 5.0   # s (height and climb rate reported at this time after separation)
      release_height: 1.5   # m (UAV above the ground at release)
    site:   # ArduPilot SITL's default home (CMAC); the launcher's position for ground stations
      latitude_deg: -35.363261   # deg (WGS-84)
      longitude_deg: 149.16523   # deg (WGS-84)
      altitude_m: 584.0   # m above mean sea level
    # the node's own keys
    compressor:
      free_air_flow: 0.0025   # m^3/s of free air (150 L/min, the paper's compressor)
    charge:
      instant: false   # true skips the compressor's time (tests): ARMED at once
    publish_rate: 200.0   # Hz
    physics_dt: 0.001   # s
    loop_period: 0.002   # s, wall period of the twin thread while launching
    time_scale: 1.0   # - (1.0 = real time)
    realtime_priority: 0   # SCHED_FIFO priority of the twin thread (0 = normal scheduling)
    cpu_latency_limit_us: 0   # µs, CPU wake-up latency asked of the kernel while launching (-1 = never ask)

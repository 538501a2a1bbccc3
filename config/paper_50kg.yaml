# The paper's case (Khrulev 2023 §3.2, docs/model.md §2) with a 50 kg UAV.
# Charge pressure: `catapult-twin design --target-speed 17.5` gives about 0.70 MPa.
uav:
  mass: 50.0                 # kg
  wing_area: 3.8             # m^2 (paper, from [17])
  lift_coefficient: 0.865    # -
  lift_to_drag: 3.0          # -
  static_thrust_ratio: 0.2   # - (k_T; 0 turns thrust off)
  propeller_rpm: 6000.0      # rpm
  propeller_diameter: 0.0    # m (0 = paper eq. 18)
  cd0: 0.033                 # - (fly-out polar C_D0; docs/model.md, the climb-out)
  induced_drag: 0.049        # - (fly-out polar k in C_D = C_D0 + k C_L^2)
  max_lift_coefficient: 1.3  # - (C_L,max, the fly-out's stall limit)
trolley:
  mass: 10.0                 # kg
  start_distance: 4.5        # m (L0)
  attach_height: 0.3         # m (H)
  roller_friction: 0.03      # - (k_f, paper 0.02-0.05)
pulley:
  diameter: 0.15             # m
  bearing_friction: 0.002    # - (k_fp)
cylinder:
  bore: 0.075                # m
  dead_length: 0.05          # m (l0, assumed)
  stroke: 4.4                # m (assumed)
  piston_gap: 0.0            # m (delta; 0 = no leak)
  piston_mass: 0.0           # kg
  piston_length: 0.05        # m (l_f, assumed)
  labyrinth_grooves: 0
  groove_width: 0.002        # m
receiver:
  volume: 0.040              # m^3
  charge_pressure_gauge: 0.70e6   # Pa
  max_pressure_gauge: 3.0e6       # Pa
launcher:
  elevation_deg: 0.0         # deg
  azimuth_deg: 353.0         # deg (true heading; ArduPilot SITL's CMAC, a site ground stations know)
environment:
  ambient_pressure: 101325.0 # Pa
  air_density: 1.225         # kg/m^3
  temperature: 293.15        # K
solver:
  dt: 0.001                  # s
  t_max: 30.0                # s (the 50 kg trolley needs ~7 s to settle, docs/model.md §9)
  method: rk4
  separation: contact
  geometry: exact
flyout:
  duration: 0.0              # s (0 = off: no climb-out after separation)
  climb_angle_deg: 2.0       # deg (commanded flight-path angle)
  response_time: 1.0         # s (climb law time constant)
  check_time: 5.0            # s (height and climb rate reported at this time after separation)
  release_height: 1.5        # m (UAV above the ground at release)
site:                        # ArduPilot SITL's default home (CMAC): where ground stations show the launcher
  latitude_deg: -35.363261   # deg (WGS-84)
  longitude_deg: 149.16523   # deg (WGS-84)
  altitude_m: 584.0          # m above mean sea level

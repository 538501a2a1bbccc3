# The pressure transducer drops out: ~/pressure goes silent, the diagnostics say so, and the
# launch itself is nominal (the physics keep the true pressure).
# Expected numbers: by the independent derivation (test/independent.py, DOP853 at rtol 1e-11,
# written from the model's equations, not from the twin's code) or by hand; test/test_scenarios.py
# recomputes each from the parameters the steps set; times are wall seconds.
# The launch speed 17.515 m/s of the default preset: independent.py (see nominal_launch.yaml);
# ambient 101325 Pa is environment.ambient_pressure.
name: pressure-sensor dropout
start: {time_scale: 10.0, charge: instant}
steps:
  - expect: {pressure: [101325.0, 1.0], within: 3}   # SAFE: vented, ambient (Pa absolute)
  - fault: {fault.pressure_sensor: dropout}
  - sleep: 0.2                                       # what was on the way still arrives
  - expect: {pressure: silent, for: 1.0}
  - expect: {diagnostics: {faults.message: "pressure sensor dropout", faults.level: WARN}}
  - call: arm
  - wait: {state: ARMED, within: 5}
  - call: release
  - expect: {launch_speed: [17.52, 0.05], within: 5}
  - expect: {state: LAUNCHED, within: 15}
  - fault: {fault.pressure_sensor: ok}
  - call: reset
  - expect: {pressure: [101325.0, 1.0], within: 3}

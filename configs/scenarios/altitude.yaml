description: >
  Driving up a mountain pass: ambient pressure ramps from 101.3 kPa (sea level) to 80 kPa (about
  1950 m) over 60 s at constant 15 deg throttle and a 60 N m load; the air temperature drops from
  298 K to 285 K. Tests the baro sensor and the fuelling's pressure correction. In a
  plant-only run the speed falls from about 3650 rpm to about 3050 rpm.
duration_s: 70.0
initial: steady
inputs:
  throttle_deg: 15.0
  load_torque_nm: 60.0
  ambient_pressure_kpa: [[0.0, 101.3], [5.0, 101.3], [65.0, 80.0]]
  ambient_temperature_k: [[0.0, 298.0], [5.0, 298.0], [65.0, 285.0]]

description: >
  Warm idle: closed throttle (0 deg), no load, 10 s. With the reference ECU the idle-speed
  controller holds the speed through the IAC; in a plant-only run the engine settles at the
  speed that actuators.open_loop.iac_pct gives (model.md (c): 27 counts give about 700 rpm).
duration_s: 10.0
initial: steady
inputs:
  throttle_deg: 0.0
  load_torque_nm: 0.0

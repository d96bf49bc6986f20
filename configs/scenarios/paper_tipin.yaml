description: >
  The paper's example (SAE 950417 Fig. 13): a free-revving engine, throttle 5 deg, after 1 s a
  ramp to 20 deg at 900 deg/s, at 2 s a ramp back to 5 deg at 900 deg/s; no load torque.
  Starts from the steady state of the t = 0 inputs (about 2500 rpm with the IAC at 52 counts).
duration_s: 3.0
initial: steady
inputs:
  throttle_deg: [[0.0, 5.0], [1.0, 5.0], [1.016667, 20.0], [2.0, 20.0], [2.016667, 5.0]]
  load_torque_nm: 0.0

description: >
  Dynamometer-style load sweep at wide-open throttle (82 deg): the load torque holds 200 N m for
  2 s, then ramps to 300 N m over 8 s and holds, so the engine walks down its full-load torque
  curve (model.md (c): 219 N m at 6000 rpm, 302 N m at 4000 rpm) from about 6000 rpm to about
  4000 rpm, slowly enough to be quasi-steady. 12 s, steady start at the t = 0 inputs.
duration_s: 12.0
initial: steady
inputs:
  throttle_deg: 82.0
  load_torque_nm:
    segments:
      - {value: 200.0, hold_s: 2.0}
      - {ramp_to: 300.0, ramp_s: 8.0}
      - {hold_s: 2.0}

description: >
  A recorded-style drive trace replayed from drive_trace.csv (pedal-to-throttle angle and road
  load torque, 0.5 s samples, 30 s): pull-away, cruise, a tip-out and a second acceleration.
  loop: true replays it for endless real-time runs.
duration_s: 30.0
initial: steady
loop: true
inputs:
  throttle_deg: {csv: drive_trace.csv, time_column: time_s, value_column: throttle_deg}
  load_torque_nm: {csv: drive_trace.csv, time_column: time_s, value_column: load_torque_nm}

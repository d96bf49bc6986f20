description: >
  Idle load step: closed throttle, a 20 N m load step at 5 s (an A/C compressor or power
  steering at full lock), 12 s. The idle-speed controller must catch the speed droop; in a
  plant-only run (IAC fixed at 52 counts) the speed falls from about 1160 rpm to about 860 rpm.
duration_s: 12.0
initial: steady
inputs:
  throttle_deg: 0.0
  load_torque_nm: {steps: [[0.0, 0.0], [5.0, 20.0]]}

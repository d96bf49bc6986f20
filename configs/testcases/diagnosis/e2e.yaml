# E2E error handling on the command frame (ECU_Command's alive counter and length, the checks of
# hil.io.rx): corrupted frames are counted and dropped one by one; only when valid commands stop
# for io.command_timeout_s (15 ms) does the target enter fail-safe. The bus faults go through the
# gateway between the bus and the target (docs/e2e.md), so the ECU sends a clean sequence.
hil_test: 1
cases:
  - name: e2e_single_bad_counters_dropped
    scenario: part_load
    duration_s: 3.0
    # one repeated alive counter in each 0.1 s from 1.0 s to 2.0 s (counter_repeat: the window's
    # first frame's counter on the next frame): the repeat is stale, and so is the frame after it
    # (its counter is two ahead of the rejected one, the reference), so 2 stale frames per window
    faults:
      - {at_s: 1.0, until_s: 1.1, target: can.ECU_Command, kind: counter_repeat}
      - {at_s: 1.1, until_s: 1.2, target: can.ECU_Command, kind: counter_repeat}
      - {at_s: 1.2, until_s: 1.3, target: can.ECU_Command, kind: counter_repeat}
      - {at_s: 1.3, until_s: 1.4, target: can.ECU_Command, kind: counter_repeat}
      - {at_s: 1.4, until_s: 1.5, target: can.ECU_Command, kind: counter_repeat}
      - {at_s: 1.5, until_s: 1.6, target: can.ECU_Command, kind: counter_repeat}
      - {at_s: 1.6, until_s: 1.7, target: can.ECU_Command, kind: counter_repeat}
      - {at_s: 1.7, until_s: 1.8, target: can.ECU_Command, kind: counter_repeat}
      - {at_s: 1.8, until_s: 1.9, target: can.ECU_Command, kind: counter_repeat}
      - {at_s: 1.9, until_s: 2.0, target: can.ECU_Command, kind: counter_repeat}
    expect:
      - {counter: can.rx.ECU_Command.stale_counter, min: 10, max: 22}
      - {event: fail_safe_entered, absent: true}   # a bad frame now and then never starves the target
  - name: e2e_burst_enters_fail_safe
    clock: lockstep   # E2E in real time: tests/rt_integration/test_rt_faults.py
    scenario: part_load
    duration_s: 3.0
    # 30 ms of frames with a wrong length: 6 command periods, twice the command timeout
    faults: [{at_s: 1.0, until_s: 1.03, target: can.ECU_Command, kind: wrong_dlc, dlc: 4}]
    expect:
      - {counter: can.rx.ECU_Command.bad_length, min: 5}
      - {event: fail_safe_entered, within_s: 0.0205, after_s: 1.0}   # 15 ms + a 5 ms period + a tick
      - {event: fail_safe_left, within_s: 0.0105, after_s: 1.03}

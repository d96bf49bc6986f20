# No DTC in a fault-free drive: the 30 s drive trace (pull-away, cruise, tip-out, second
# acceleration) must set none of the sensor codes the fault cases expect (the false-positive
# check; tests/runner/test_diagnosis_lockstep.py runs it for 60 s and checks every code).
hil_test: 1
cases:
  - name: no_dtc_fault_free_drive
    clock: lockstep   # 30 s of drive: offline only (and its scenario reads a CSV)
    scenario: drive_trace
    expect:
      - {dtc: P0102, absent: true}
      - {dtc: P0107, absent: true}
      - {dtc: P0108, absent: true}
      - {dtc: P0113, absent: true}
      - {dtc: P0117, absent: true}
      - {dtc: P0123, absent: true}
      - {dtc: P0131, absent: true}
      - {dtc: P0335, absent: true}
      - {dtc: P0101, absent: true}

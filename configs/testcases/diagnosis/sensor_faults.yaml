# A DTC for each sensor fault (SAE J2012 codes), set within 0.5 s of the fault and not before.
#
# The faults are the scenario's faults: list (docs/faults.md): the HIL inserts them at its I/O
# boundary, the reference ECU sees them only in the frames, and the target decodes the ECU's
# ECU_Diag frame into the dtc_<code> log columns these expectations read.
#
# Limits: a circuit fault is out of the sensor's range at once; the ECU debounces it
# (ecu.diagnosis.debounce_s, 0.1 s) before setting the code, so 0.5 s after the fault at 1.5 s
# is a generous upper bound (measured: 0.100-0.106 s). Before the fault no code may be set.
# Open circuits: MAP, baro, MAF, TPS and EGO inputs have a pull-down (an open wire reads 0 V, the
# "low" code), the NTC temperature inputs a pull-up (an open wire reads cold, the "high" code).
hil_test: 1
cases:
  - name: dtc_map_low
    scenario: part_load
    duration_s: 3.0
    faults: [{at_s: 1.5, target: sensors.map, kind: short_to_ground}]
    expect:
      - {dtc: P0107, present: true, within_s: 0.5, after_s: 1.5}
      - {dtc: P0108, absent: true}
  - name: dtc_map_high
    scenario: part_load
    duration_s: 3.0
    faults: [{at_s: 1.5, target: sensors.map, kind: short_to_supply}]
    expect:
      - {dtc: P0108, present: true, within_s: 0.5, after_s: 1.5}
      - {dtc: P0107, absent: true}
  - name: dtc_maf_low
    scenario: part_load
    duration_s: 3.0
    faults: [{at_s: 1.5, target: sensors.maf, kind: short_to_ground}]
    expect:
      - {dtc: P0102, present: true, within_s: 0.5, after_s: 1.5}
      # with the MAF failed an AMS ECU falls back to speed-density fuelling: no stall
      - {event: engine_stalled, absent: true}
  - name: dtc_tps_high
    scenario: part_load
    duration_s: 3.0
    faults: [{at_s: 1.5, target: sensors.tps, kind: short_to_supply}]
    expect:
      - {dtc: P0123, present: true, within_s: 0.5, after_s: 1.5}
  - name: dtc_coolant_low
    scenario: part_load
    duration_s: 3.0
    faults: [{at_s: 1.5, target: sensors.coolant, kind: short_to_ground}]
    expect:
      - {dtc: P0117, present: true, within_s: 0.5, after_s: 1.5}
      # shorted NTC: reads 215 degC (hot); the ECU uses 90 degC instead
  - name: dtc_manifold_temp_high
    scenario: part_load
    duration_s: 3.0
    faults: [{at_s: 1.5, target: sensors.manifold_air, kind: open_circuit}]
    expect:
      - {dtc: P0113, present: true, within_s: 0.5, after_s: 1.5}
      # open NTC: reads -40 degC (cold)
  - name: dtc_ego_low
    scenario: part_load
    duration_s: 3.0
    set: {ecu.ego.enabled: true}
    # the sensor wire shorted to ground while the trim runs: the low-voltage code, the trim's
    # loop opens (EGO substituted as implausible) and the engine runs on. A sensor stuck lean but
    # in range (0.1 V) sets no code: that needs a closed-loop activity check (P0133/P0134 or the
    # fuel-trim codes P0171/P0172), which the reference ECU does not have.
    faults: [{at_s: 1.5, target: sensors.ego, kind: short_to_ground}]
    expect:
      - {dtc: P0131, present: true, within_s: 0.5, after_s: 1.5}
      - {event: engine_stalled, absent: true}
  - name: dtc_speed_sensor_lost
    scenario: part_load
    duration_s: 3.0
    faults: [{at_s: 1.5, target: sensors.speed, kind: lost}]
    expect:
      - {dtc: P0335, present: true, within_s: 0.5, after_s: 1.5}

# AUTOSAR E2E on the HIL <-> ECU link (docs/e2e.md): the shipped contract with an E2E header on
# HIL_Engine1, HIL_Engine2 and ECU_Command (dbc/hil_engine_e2e.dbc), profile 11.
#
#   hil sim --scenario paper_tipin --ecu ams --config configs/examples/e2e.yaml
#
# HIL_Engine1 carries the DataID implicitly (mode both: 64 bits of signals and header leave no
# room for the nibble); HIL_Engine2 and ECU_Command send its high nibble too (mode nibble), so a
# random frame on the command id passes CRC and DataID with probability 2^-16. The DBC gives
# HIL_Status no CRC signal: it is supervised on its alive counter alone, and the report says
# "counter only". The reference ECU reads the same map: it protects its commands and checks the
# HIL's frames with the same settings.
can:
  dbc: dbc/hil_engine_e2e.dbc         # relative to this file, else a file hil ships
  signal_map:
    nodes: {hil: HIL, ecu: ECU}
    sensors:
      speed_rpm: HIL_Engine1.EngineSpeed
      map_kpa: HIL_Engine1.ManifoldPressure
      maf_g_s: HIL_Engine1.MassAirFlow
      throttle_deg: HIL_Engine1.ThrottlePosition
      maf_v: HIL_Engine1.MafSensorVoltage
      ego_v: HIL_Engine2.EgoVoltage
      manifold_temp_degc: HIL_Engine2.ManifoldTemp
      coolant_temp_degc: HIL_Engine2.CoolantTemp
      ambient_temp_degc: HIL_Engine2.AmbientTemp
      baro_kpa: HIL_Engine2.BaroPressure
    status:
      tick_count: HIL_Status.TickCount
      overrun_count: HIL_Status.OverrunCount
      fail_safe: HIL_Status.FailSafeActive
      engine_stalled: HIL_Status.EngineStalled
      rejected_frames: HIL_Status.RejectedFrames
    commands:
      pulse_width_ms: ECU_Command.InjectorPulseWidth
      soi_to_ivc_deg: ECU_Command.SoiToIvc
      spark_adv_deg: ECU_Command.SparkAdvance
      egr_pct: ECU_Command.EgrValveCmd
      iac_pct: ECU_Command.IacValveCmd
    frames:
      # CRC and counter positions come from the DBC (the *CRC signal and the alive counter);
      # timeout_s defaults to two periods of the frame, window to the E2E library's defaults
      HIL_Engine1:
        alive_counter: Engine1Counter
        e2e: {profile: P11, data_id: 0x100, data_id_mode: both}
      HIL_Engine2:
        alive_counter: Engine2Counter
        e2e: {profile: P11, data_id: 0x101, data_id_mode: nibble}
      HIL_Status:
        alive_counter: StatusCounter
        e2e: {profile: P11, data_id: 0x110}        # no CRC signal in the DBC: counter only
      ECU_Command:
        alive_counter: AliveCounter
        e2e: {profile: P11, data_id: 0x200, data_id_mode: nibble}
# the two signals the E2E header made narrower (docs/e2e.md, *The E2E contract*)
sensors:
  maf:
    linearised_lsb_g_s: 0.0625        # MassAirFlow: 12 bits, 0..255.9 g/s
  speed:
    lsb_rpm: 0.5                      # EngineSpeed: 14 bits, 0..8191.5 rpm

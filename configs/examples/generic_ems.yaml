# A production-style EMS matrix (dbc/examples/generic_ems.dbc) on the default 3.8 L V6.
#
#   hil sim --scenario paper_tipin --ecu ams --dbc dbc/examples/generic_ems.dbc \
#           --config configs/examples/generic_ems.yaml
#
# The DBC has other ids (EngSensors1 is 29-bit), other names, Motorola signals, other units
# (MAP in hPa, MAF in kg/h, coolant in K with an offset, pulse width in us, baro in mbar), a
# frame without GenMsgCycleTime (EngSensors2: its period is given below) and signals this map
# does not name (OilPress, FuelPumpReq: they go out at their GenSigStartValue). Its multiplexed
# wideband frame EngSensors3 is used by generic_ems_wideband.yaml. The sensor
# scalings are the default configuration's, expressed in the DBC's units, so the run matches
# the shipped DBC's. See docs/can.md for the keys.
can:
  dbc: dbc/examples/generic_ems.dbc   # relative to this file, else a file hil ships
  rest_bus: false                     # true: the rig also sends RigInfo (1 s) and EngSensors3
                                      #   (10 ms, page by page) at their start values
  signal_map:
    nodes: {hil: TestRig, ecu: EMS}
    sensors:
      speed_rpm: EngSensors1.EngSpeed
      map_kpa: EngSensors1.ManAbsPress
      maf_g_s: EngSensors1.AirMassFlow
      throttle_deg: EngSensors1.ThrPos
      maf_v: EngSensors1.AirMassSensVolt
      ego_v: EngSensors2.LambdaSensVolt
      manifold_temp_degc: EngSensors2.IntakeAirTemp
      coolant_temp_degc: EngSensors2.CoolantTempK
      ambient_temp_degc: EngSensors2.AmbAirTemp
      baro_kpa: EngSensors2.AmbPress
    status:
      tick_count: RigStatus.RigTickCnt
      overrun_count: RigStatus.RigOverruns
      fail_safe: RigStatus.RigFailSafe
      engine_stalled: RigStatus.RigStalled
      rejected_frames: RigStatus.RigRejected
    commands:
      pulse_width_ms: EMS_Actuators.InjPulseWidth
      soi_to_ivc_deg: EMS_Actuators.SoiIvcAngle
      spark_adv_deg: EMS_Actuators.IgnAdvance
      egr_pct: EMS_Actuators.EgrDuty
      iac_pct: EMS_Actuators.IdleAirPos
    frames:
      EngSensors1: {alive_counter: EngSensors1Cnt}
      EngSensors2: {alive_counter: EngSensors2Cnt, period_ms: 10}   # no GenMsgCycleTime in the DBC
      RigStatus: {alive_counter: RigStatusCnt}
      EMS_Actuators: {alive_counter: EMS_AliveCnt}

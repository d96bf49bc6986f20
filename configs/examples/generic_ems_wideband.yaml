# The production-style EMS matrix (dbc/examples/generic_ems.dbc) with a WIDEBAND EGO on a
# multiplexed frame, on the default 3.8 L V6:
#
#   hil sim --scenario part_load --ecu ams --config configs/examples/generic_ems_wideband.yaml \
#           --set ecu.ego.enabled=true --set disturbances.injector_flow_scale=1.1
#
# The same map as generic_ems.yaml, except the EGO: instead of the narrowband voltage
# (EngSensors2.LambdaSensVolt, now sent at its start value) the rig sends the measured lambda of a
# wideband sensor (sensors.ego.wideband_tau_s lag, quantised at LambdaAct's 0.001) on page 0 of
# EngSensors3, a multiplexed frame (selector EngSens3Page: page 0 lambda, 1 air/fuel ratio,
# 2 exhaust gas temperature). The rig sends one page per 10 ms period, round-robin, so the lambda
# is refreshed every 30 ms; the pages it does not map carry their start values. The reference ECU
# decodes by selector and trims on the proportional lambda error (ecu.ego.wideband_*). For AFR
# instead of lambda: ego_afr: EngSensors3.AirFuelRatio (AFR = lambda * engine.af_stoich).
# See docs/can.md for the keys.
can:
  dbc: dbc/examples/generic_ems.dbc   # relative to this file, else a file hil ships
  rest_bus: false                     # true: the rig also sends RigInfo (1 s, start values)
  signal_map:
    nodes: {hil: TestRig, ecu: EMS}
    sensors:
      speed_rpm: EngSensors1.EngSpeed
      map_kpa: EngSensors1.ManAbsPress
      maf_g_s: EngSensors1.AirMassFlow
      throttle_deg: EngSensors1.ThrPos
      maf_v: EngSensors1.AirMassSensVolt
      ego_lambda: EngSensors3.LambdaAct     # page 0 of the multiplexed EngSensors3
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
      EngSensors3: {alive_counter: EngSensors3Cnt}                  # 10 ms, one page per period
      RigStatus: {alive_counter: RigStatusCnt}
      EMS_Actuators: {alive_counter: EMS_AliveCnt}

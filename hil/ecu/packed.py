"""The ECU calibration as three flat arrays for the njit controller step, packed once.

:func:`pack_calibration` turns an :class:`~hil.ecu.calibration.EcuCalibration` into the scalar
array ``cal[C_*]`` (:mod:`hil.ecu.layout`; flags and the fuel mode / injector model as 0.0/1.0),
one ``float64`` array holding every table's breakpoints and values, and an ``int64`` array that
locates each table in it. Three arrays instead of a record: numba unboxes a record field by field
on every call from Python, an array costs ~0.1-0.2 us.
"""

from __future__ import annotations

import numpy as np

from hil.ecu import layout as lay
from hil.ecu.calibration import EcuCalibration
from hil.lookup import Lookup1D, Lookup2D


def pack_calibration(cal: EcuCalibration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(cal float64[N_CAL], tables float64[:], offsets int64[N_TABLES*TB_STRIDE])`` of ``cal``.

    The derived constants are computed here exactly as the pure-Python controller computed them
    (``speed_density_c1``, the inverse injector table's last point and slope), so the kernel's
    arithmetic sees the same doubles.
    """
    c = np.zeros(lay.N_CAL, dtype=np.float64)
    ego, idle, lim = cal.ego, cal.idle, cal.inputs
    inv = cal.injector_inverse
    c[lay.C_PERIOD_S] = cal.period_s
    c[lay.C_SPEED_DENSITY] = 0.0 if cal.fuel_mode == "ams" else 1.0
    c[lay.C_SD_C1] = cal.speed_density_c1
    c[lay.C_CYLINDERS] = float(cal.cylinders)
    c[lay.C_TARGET_AF] = cal.target_af
    c[lay.C_MIN_SPEED_RPM] = cal.min_speed_rpm
    c[lay.C_REV_LIMIT_RPM] = cal.rev_limit_rpm
    c[lay.C_REV_LIMIT_HYSTERESIS_RPM] = cal.rev_limit_hysteresis_rpm
    c[lay.C_TRANSIENT_ENABLED] = float(cal.transient_enabled)
    c[lay.C_FAST_FRACTION] = cal.fast_fraction
    c[lay.C_SLOW_TAU_S] = cal.slow_tau_s
    c[lay.C_INJECTOR_TABLE] = 1.0 if cal.injector_model == "table" else 0.0
    c[lay.C_INJECTOR_FLOW_G_S] = cal.injector_flow_g_s
    c[lay.C_INJECTOR_DEAD_TIME_MS] = cal.injector_dead_time_ms
    # beyond the table's longest pulse the injector is linear with its last slope
    c[lay.C_INJ_LAST_MG] = inv.x[-1]
    c[lay.C_INJ_LAST_MS] = inv.y[-1]
    c[lay.C_INJ_LAST_MS_PER_MG] = (inv.y[-1] - inv.y[-2]) / (inv.x[-1] - inv.x[-2])
    c[lay.C_MAX_PULSE_WIDTH_MS] = cal.max_pulse_width_ms
    c[lay.C_MAX_DUTY] = cal.max_duty
    c[lay.C_SOI_TO_IVC_DEG] = cal.soi_to_ivc_deg
    c[lay.C_MIN_ADVANCE_DEG] = cal.min_advance_deg
    c[lay.C_MAX_ADVANCE_DEG] = cal.max_advance_deg
    c[lay.C_EGR_OFF] = float(cal.egr_schedule.is_zero())
    c[lay.C_EGO_ENABLED] = float(ego.enabled)
    c[lay.C_EGO_SWITCH_V] = ego.switch_voltage_v
    c[lay.C_EGO_PROPORTIONAL] = ego.proportional
    c[lay.C_EGO_INTEGRAL_PER_S] = ego.integral_per_s
    c[lay.C_EGO_INTEGRAL_LIMIT] = ego.integral_limit
    c[lay.C_EGO_MIN_COOLANT_DEGC] = ego.min_coolant_degc
    c[lay.C_EGO_MIN_SPEED_RPM] = ego.min_speed_rpm
    c[lay.C_EGO_ENABLE_DELAY_S] = ego.enable_delay_s
    c[lay.C_EGO_MAX_THROTTLE_RATE_DEG_S] = ego.max_throttle_rate_deg_s
    c[lay.C_EGO_THROTTLE_FILTER_S] = ego.throttle_filter_s
    c[lay.C_EGO_TRANSIENT_HOLD_S] = ego.transient_hold_s
    c[lay.C_IDLE_ENABLED] = float(idle.enabled)
    c[lay.C_IDLE_TARGET_RPM] = idle.target_rpm
    c[lay.C_IDLE_THROTTLE_THRESHOLD_DEG] = idle.throttle_threshold_deg
    c[lay.C_IDLE_FEED_FORWARD_PCT] = idle.feed_forward_pct
    c[lay.C_IDLE_KP_PCT_PER_RPM] = idle.kp_pct_per_rpm
    c[lay.C_IDLE_KI_PCT_PER_RPM_S] = idle.ki_pct_per_rpm_s
    c[lay.C_IDLE_INTEGRAL_BAND_RPM] = idle.integral_band_rpm
    c[lay.C_IDLE_MAX_CLOSE_RATE_PCT_S] = idle.max_close_rate_pct_s
    c[lay.C_IDLE_MIN_PCT] = idle.min_pct
    c[lay.C_IDLE_MAX_PCT] = idle.max_pct
    c[lay.C_IDLE_HOLD_PCT] = idle.hold_pct
    c[lay.C_TIMEOUT_S] = lim.timeout_s
    for index, (lo, hi) in (
        (lay.C_SPEED_RPM_RANGE, lim.speed_rpm),
        (lay.C_MAP_KPA_RANGE, lim.map_kpa),
        (lay.C_MAF_G_S_RANGE, lim.maf_g_s),
        (lay.C_THROTTLE_DEG_RANGE, lim.throttle_deg),
        (lay.C_EGO_V_RANGE, lim.ego_v),
        (lay.C_MANIFOLD_TEMP_DEGC_RANGE, lim.manifold_temp_degc),
        (lay.C_COOLANT_TEMP_DEGC_RANGE, lim.coolant_temp_degc),
    ):
        c[index] = lo
        c[index + 1] = hi
    c[lay.C_DEFAULT_MANIFOLD_TEMP_DEGC] = lim.default_manifold_temp_degc
    c[lay.C_EGO_WIDEBAND] = 0.0  # the node sets it when its map carries a wideband EGO
    c[lay.C_EGO_STOICH_AFR] = ego.stoich_afr
    c[lay.C_EGO_WB_KP] = ego.wideband_kp
    c[lay.C_EGO_WB_KI_PER_S] = ego.wideband_ki_per_s
    c[lay.C_EGO_LAMBDA_RANGE], c[lay.C_EGO_LAMBDA_RANGE + 1] = lim.ego_lambda

    tables: list[float] = []
    offsets = np.full(lay.N_TABLES * lay.TB_STRIDE, -1, dtype=np.int64)
    for table_id, table in (
        (lay.T_VOLUMETRIC_EFFICIENCY, cal.volumetric_efficiency),
        (lay.T_INJECTOR_INVERSE, cal.injector_inverse),
        (lay.T_MBT_SPARK, cal.mbt_spark),
        (lay.T_EGR_SPARK_CORRECTION, cal.egr_spark_correction),
        (lay.T_EGR_SCHEDULE, cal.egr_schedule),
    ):
        _append_table(tables, offsets[table_id * lay.TB_STRIDE:(table_id + 1) * lay.TB_STRIDE],
                      table)
    return c, np.array(tables, dtype=np.float64), offsets


def _append_table(tables: list[float], where: np.ndarray, table: Lookup1D | Lookup2D) -> None:
    """Append one table's breakpoints and values to ``tables``; write its TB_* slots to ``where``."""
    where[lay.TB_X] = len(tables)
    where[lay.TB_NX] = len(table.x)
    tables.extend(table.x)
    where[lay.TB_Y] = len(tables)
    where[lay.TB_NY] = len(table.y)
    tables.extend(table.y)
    if isinstance(table, Lookup2D):
        where[lay.TB_Z] = len(tables)
        for row in table.z:
            tables.extend(row)

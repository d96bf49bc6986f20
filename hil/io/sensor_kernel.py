"""Sensor dynamics and ADC as Numba kernels: the part of the boundary a runner fuses with the plant.

Two kernels, both allocation-free and deterministic (noise is drawn outside and passed in, the
QuantEcon way):

- :func:`sensor_step` advances the sensor state ``ss`` by one step from the plant outputs ``y``
  (indices of :mod:`hil.engine.layout`): first-order lags (MAP, baro, hot-wire AMS, temperatures),
  the switching EGO sensor (mixing lag, static characteristic, asymmetric response), the speed
  measurement, and the analog sensor voltages.
- :func:`adc_counts` turns the voltages into ADC codes ``round(v/q + n)``, ``q = vref/(2^bits-1)``,
  ``n ~ U(-1/2, 1/2)`` LSB, and the digital signals into their raw CAN values.

The EGO models (narrowband characteristic, wideband raw value) are in :mod:`hil.io.ego_kernel`.

The lags use the exact discretisation of ``dx/dt = (u - x)/tau`` for a held input,
``x += (u - x)(1 - exp(-dt/tau))``: stable for any step and equal to the analytic step response at
the sample instants, so results do not depend on the plant's step size.
"""

from __future__ import annotations

import math
from typing import Final, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from hil.engine.layout import (
    Y_AF_EXH,
    Y_MAP_KPA,
    Y_MDOT_AI_KG_S,
    Y_PAMB_KPA,
    Y_SPEED_RAD_S,
    Y_TAMB_K,
    Y_THROTTLE_DEG,
    Y_TMAN_K,
)
from hil.io import sensor_gains as sg
from hil.io.ego_kernel import ego_static_v, wideband_raw

# ---- sensor state ss (float64[::1], length N_S) ------------------------------------------------
S_MAP_KPA: Final = 0  # lagged manifold pressure seen by the MAP sensor
S_BARO_KPA: Final = 1
S_MAF_KG_S: Final = 2  # lagged air flow seen by the hot wire (gain error included)
S_TMAN_K: Final = 3
S_TCOOL_K: Final = 4
S_TAMB_K: Final = 5
S_EGO_LAMBDA: Final = 6  # lambda after exhaust mixing
S_EGO_V: Final = 7  # analog EGO voltage
S_SPEED_RPM: Final = 8  # measured speed (exact, or the held firing-interval mean)
S_THROTTLE_DEG: Final = 9
S_CRANK_DEG: Final = 10  # crank angle since the last firing event (firing_average mode)
S_TIME_S: Final = 11  # the sensor model's own clock
S_EVENT_TIME_S: Final = 12  # time of the last firing event
S_MAP_V: Final = 13  # analog voltages at the ADC inputs
S_BARO_V: Final = 14
S_MAF_V: Final = 15
S_TPS_V: Final = 16
S_EGO_WB_LAMBDA: Final = 17  # lambda measured by a wideband sensor (its own lag after mixing)
N_S: Final = 18

# ---- raw CAN values (int64[::1], length N_C), one per DBC sensor signal --------------------------
C_MAP: Final = 0
C_BARO: Final = 1
C_MAF_V: Final = 2
C_TPS: Final = 3
C_EGO: Final = 4
C_MAF: Final = 5  # MassAirFlow, linearised: raw = round(mdot(v_q) / lsb)
C_SPEED: Final = 6
C_TMAN: Final = 7
C_TCOOL: Final = 8
C_TAMB: Final = 9
C_EGO_WB: Final = 10  # the wideband EGO: raw = round((lambda * gain - offset) / factor) of its signal
N_C: Final = 11

#: DBC signal name of each raw value, index C_*
SIGNAL_NAMES: Final = (
    "ManifoldPressure",
    "BaroPressure",
    "MafSensorVoltage",
    "ThrottlePosition",
    "EgoVoltage",
    "MassAirFlow",
    "EngineSpeed",
    "ManifoldTemp",
    "CoolantTemp",
    "AmbientTemp",
    "EgoWideband",
)

#: the measured values the log keeps (as the ECU decodes them), index M_*
M_MAP_KPA: Final = 0  # ManifoldPressure
M_MAF_G_S: Final = 1  # MassAirFlow
M_SPEED_RPM: Final = 2  # EngineSpeed
M_TPS_DEG: Final = 3  # ThrottlePosition
M_EGO_V: Final = 4  # the EGO as sent: EgoVoltage V, or the wideband lambda or AFR
M_EGO: Final = M_EGO_V
N_M: Final = 5
#: the DBC signal of each measured value, index M_*
MEASURED_SIGNALS: Final = (
    "ManifoldPressure", "MassAirFlow", "EngineSpeed", "ThrottlePosition", "EgoVoltage"
)
#: the measured value (M_*) of each raw value (C_*) that has one
MEASURED_OF_COUNT: Final = {C_MAP: M_MAP_KPA, C_MAF: M_MAF_G_S, C_SPEED: M_SPEED_RPM,
                            C_TPS: M_TPS_DEG, C_EGO: M_EGO, C_EGO_WB: M_EGO}

#: ADC channels: the noise vector has one entry per channel, in this order (N_ADC entries)
A_MAP: Final = 0
A_BARO: Final = 1
A_MAF: Final = 2
A_TPS: Final = 3
A_EGO: Final = 4
N_ADC: Final = 5

F64Array = npt.NDArray[np.float64]
I64Array = npt.NDArray[np.int64]

_RAD_S_TO_RPM: Final = 30.0 / math.pi
_RAD_TO_DEG: Final = 180.0 / math.pi
_ZERO_C_K: Final = 273.15


class SensorParams(NamedTuple):
    """Parameters of :func:`sensor_step` and :func:`adc_counts`, all floats (one Numba type)."""

    map_tau_s: float
    map_p_lo_kpa: float
    map_v_lo_v: float
    map_v_per_kpa: float
    baro_tau_s: float
    baro_p_lo_kpa: float
    baro_v_lo_v: float
    baro_v_per_kpa: float
    maf_tau_s: float
    maf_v_zero_v: float
    maf_v_span_v: float
    maf_full_scale_kg_s: float
    maf_gain: float  # disturbances.maf_gain_scale: the meter reads gain * true flow
    maf_lsb_g_s: float
    tps_angle_lo_deg: float
    tps_v_lo_v: float
    tps_v_per_deg: float
    speed_average: float  # 1.0: firing-interval mean, 0.0: exact
    firing_interval_deg: float
    speed_lsb_rpm: float
    ego_mix_tau_s: float
    ego_tau_lean_to_rich_s: float
    ego_tau_rich_to_lean_s: float
    ego_v_lean_v: float
    ego_v_rich_v: float
    ego_slope: float
    af_stoich: float
    temp_tau_s: float
    temp_lsb_k: float
    temp_offset_degc: float
    coolant_k: float
    q_map_v: float  # ADC LSB of each channel, vref / (2^bits - 1)
    q_baro_v: float
    q_maf_v: float
    q_tps_v: float
    q_ego_v: float
    max_map: float  # largest ADC code of each channel, 2^bits - 1
    max_baro: float
    max_maf: float
    max_tps: float
    max_ego: float
    # the wideband EGO (set from the signal map by SensorModel.configure_ego; off by default)
    ego_wb_on: float  # 1.0: the map sends a wideband lambda/AFR (the lag is stepped)
    ego_wb_tau_s: float  # sensors.ego.wideband_tau_s
    ego_wb_gain: float  # 1 for lambda, engine.af_stoich for AFR
    ego_wb_lsb: float  # the signal's factor in the quantity's unit (lambda or AFR)
    ego_wb_offset: float  # the signal's offset in the quantity's unit
    ego_wb_raw_min: float  # the signal's raw range (saturation)
    ego_wb_raw_max: float


N_PARAMS: Final = 48
assert len(SensorParams._fields) == N_PARAMS

@njit(cache=True)
def maf_flow_kg_s(v: float, v_zero: float, v_span: float, full_scale_kg_s: float) -> float:
    """Inverse hot-wire transfer: the flow the ECU reads from voltage v (0 below v_zero)."""
    if v <= v_zero:
        return 0.0
    r = (v - v_zero) / v_span
    return full_scale_kg_s * r * r


@njit(cache=True)
def _measure_speed(ss: F64Array, sp: SensorParams, w_rad_s: float, dt_s: float) -> None:
    rpm_exact = w_rad_s * _RAD_S_TO_RPM
    t_end = ss[S_TIME_S] + dt_s
    if sp.speed_average <= 0.0:
        ss[S_SPEED_RPM] = rpm_exact
        ss[S_TIME_S] = t_end
        return
    interval = sp.firing_interval_deg
    rate_deg_s = max(w_rad_s, 0.0) * _RAD_TO_DEG
    theta = ss[S_CRANK_DEG]
    t = ss[S_TIME_S]
    # crank angle grows linearly within a step (w held): find every firing event in it exactly
    while rate_deg_s > 0.0 and theta + rate_deg_s * (t_end - t) >= interval:
        t += (interval - theta) / rate_deg_s
        period_s = t - ss[S_EVENT_TIME_S]
        if period_s > 0.0:
            ss[S_SPEED_RPM] = interval / period_s / 6.0  # deg/s -> rpm
        ss[S_EVENT_TIME_S] = t
        theta = 0.0
    ss[S_CRANK_DEG] = theta + rate_deg_s * (t_end - t)
    ss[S_TIME_S] = t_end
    # no event for longer than the last period: the mean speed can only be lower (a stalling
    # engine reads towards 0 instead of holding its last value)
    since_s = t_end - ss[S_EVENT_TIME_S]
    if since_s > 0.0:
        ss[S_SPEED_RPM] = min(ss[S_SPEED_RPM], interval / since_s / 6.0)


@njit(cache=True)
def sensor_step(ss: F64Array, sp: SensorParams, y: F64Array, dt_s: float) -> None:
    """Advance the sensor state by ``dt_s`` from the plant outputs of this step.

    :param ss: ndarray(float64, ndim=1), length N_S, the sensor state (indices S_*), updated.
    :param sp: :class:`SensorParams`.
    :param y: ndarray(float64, ndim=1), the plant outputs (indices Y_* of hil.engine.layout).
    :param dt_s: step, s; 0 only recomputes the voltages.

    Notes: jit-compiled by Numba; no allocation. A loop of equal steps calls
    :func:`sensor_step_gains` with the gains computed once instead.
    """
    sensor_step_gains(ss, sp, sg.sensor_gains(sp, dt_s), y, dt_s)


@njit(cache=True)
def sensor_step_gains(ss: F64Array, sp: SensorParams, g: sg.Gains, y: F64Array, dt_s: float) -> None:
    """:func:`sensor_step` with the lags' gains for ``dt_s`` given
    (:func:`hil.io.sensor_gains.sensor_gains`)."""
    a = g[sg.G_MAP]
    ss[S_MAP_KPA] += a * (y[Y_MAP_KPA] - ss[S_MAP_KPA])
    a = g[sg.G_BARO]
    ss[S_BARO_KPA] += a * (y[Y_PAMB_KPA] - ss[S_BARO_KPA])
    a = g[sg.G_MAF]
    ss[S_MAF_KG_S] += a * (sp.maf_gain * y[Y_MDOT_AI_KG_S] - ss[S_MAF_KG_S])
    a = g[sg.G_TEMP]
    ss[S_TMAN_K] += a * (y[Y_TMAN_K] - ss[S_TMAN_K])
    ss[S_TCOOL_K] += a * (sp.coolant_k - ss[S_TCOOL_K])
    ss[S_TAMB_K] += a * (y[Y_TAMB_K] - ss[S_TAMB_K])
    ss[S_THROTTLE_DEG] = y[Y_THROTTLE_DEG]

    a = g[sg.G_EGO_MIX]
    ss[S_EGO_LAMBDA] += a * (y[Y_AF_EXH] / sp.af_stoich - ss[S_EGO_LAMBDA])
    v_static = ego_static_v(ss[S_EGO_LAMBDA], sp.ego_v_lean_v, sp.ego_v_rich_v, sp.ego_slope)
    # a rising voltage is a lean-to-rich transition, which zirconia cells make faster
    if v_static > ss[S_EGO_V]:
        a = g[sg.G_EGO_LEAN_TO_RICH]
    else:
        a = g[sg.G_EGO_RICH_TO_LEAN]
    ss[S_EGO_V] += a * (v_static - ss[S_EGO_V])
    if sp.ego_wb_on != 0.0:  # the wideband cell sees the same mixed exhaust, with its own lag
        a = g[sg.G_EGO_WB]
        ss[S_EGO_WB_LAMBDA] += a * (ss[S_EGO_LAMBDA] - ss[S_EGO_WB_LAMBDA])

    _measure_speed(ss, sp, y[Y_SPEED_RAD_S], dt_s)

    ss[S_MAP_V] = sp.map_v_lo_v + sp.map_v_per_kpa * (ss[S_MAP_KPA] - sp.map_p_lo_kpa)
    ss[S_BARO_V] = sp.baro_v_lo_v + sp.baro_v_per_kpa * (ss[S_BARO_KPA] - sp.baro_p_lo_kpa)
    flow_ratio = max(ss[S_MAF_KG_S], 0.0) / sp.maf_full_scale_kg_s
    ss[S_MAF_V] = sp.maf_v_zero_v + sp.maf_v_span_v * math.sqrt(flow_ratio)
    ss[S_TPS_V] = sp.tps_v_lo_v + sp.tps_v_per_deg * (ss[S_THROTTLE_DEG] - sp.tps_angle_lo_deg)


@njit(cache=True)
def sensor_reset(ss: F64Array, sp: SensorParams, y: F64Array) -> None:
    """Put every lag at the steady value of ``y`` (the state a long hold of ``y`` reaches).

    :param ss: ndarray(float64, ndim=1), length N_S, overwritten.
    """
    ss[S_MAP_KPA] = y[Y_MAP_KPA]
    ss[S_BARO_KPA] = y[Y_PAMB_KPA]
    ss[S_MAF_KG_S] = sp.maf_gain * y[Y_MDOT_AI_KG_S]
    ss[S_TMAN_K] = y[Y_TMAN_K]
    ss[S_TCOOL_K] = sp.coolant_k
    ss[S_TAMB_K] = y[Y_TAMB_K]
    lam = y[Y_AF_EXH] / sp.af_stoich
    ss[S_EGO_LAMBDA] = lam
    ss[S_EGO_V] = ego_static_v(lam, sp.ego_v_lean_v, sp.ego_v_rich_v, sp.ego_slope)
    ss[S_EGO_WB_LAMBDA] = lam
    rpm = max(y[Y_SPEED_RAD_S], 0.0) * _RAD_S_TO_RPM
    ss[S_SPEED_RPM] = rpm
    # a firing event at t = 0: the first measured period starts now
    ss[S_CRANK_DEG] = 0.0
    ss[S_TIME_S] = 0.0
    ss[S_EVENT_TIME_S] = 0.0
    sensor_step_gains(ss, sp, sg.sensor_gains(sp, 0.0), y, 0.0)  # sensor_step, one compile less


@njit(cache=True)
def _code(v: float, q: float, max_code: float, noise_lsb: float) -> int:
    c = math.floor(v / q + noise_lsb + 0.5)
    return int(min(max(c, 0.0), max_code))


@njit(cache=True)
def _digital(value: float, lsb: float) -> int:
    return int(max(math.floor(value / lsb + 0.5), 0.0))


@njit(cache=True)
def adc_counts(
    ss: F64Array, sp: SensorParams, noise_lsb: F64Array, counts: I64Array
) -> None:
    """Sample the ADC and the digital inputs into the raw CAN values.

    :param ss: ndarray(float64, ndim=1), length N_S, the sensor state.
    :param sp: :class:`SensorParams`.
    :param noise_lsb: ndarray(float64, ndim=1), length N_ADC, dither in LSB per ADC channel
        (U(-1/2, 1/2), or zeros for no noise), index A_*.
    :param counts: ndarray(int64, ndim=1), length N_C, written: raw value per DBC signal, index C_*.

    Notes: jit-compiled by Numba; no allocation. ADC codes saturate at 0 and 2^bits - 1.
    """
    counts[C_MAP] = _code(ss[S_MAP_V], sp.q_map_v, sp.max_map, noise_lsb[A_MAP])
    counts[C_BARO] = _code(ss[S_BARO_V], sp.q_baro_v, sp.max_baro, noise_lsb[A_BARO])
    maf_code = _code(ss[S_MAF_V], sp.q_maf_v, sp.max_maf, noise_lsb[A_MAF])
    counts[C_MAF_V] = maf_code
    counts[C_TPS] = _code(ss[S_TPS_V], sp.q_tps_v, sp.max_tps, noise_lsb[A_TPS])
    counts[C_EGO] = _code(ss[S_EGO_V], sp.q_ego_v, sp.max_ego, noise_lsb[A_EGO])
    # the ECU linearises the quantised voltage: MassAirFlow carries that, not the true flow
    mdot = maf_flow_kg_s(
        maf_code * sp.q_maf_v, sp.maf_v_zero_v, sp.maf_v_span_v, sp.maf_full_scale_kg_s
    )
    counts[C_MAF] = _digital(mdot * 1000.0, sp.maf_lsb_g_s)
    counts[C_SPEED] = _digital(ss[S_SPEED_RPM], sp.speed_lsb_rpm)
    off_k = sp.temp_offset_degc + _ZERO_C_K
    counts[C_TMAN] = _digital(ss[S_TMAN_K] - off_k, sp.temp_lsb_k)
    counts[C_TCOOL] = _digital(ss[S_TCOOL_K] - off_k, sp.temp_lsb_k)
    counts[C_TAMB] = _digital(ss[S_TAMB_K] - off_k, sp.temp_lsb_k)
    counts[C_EGO_WB] = wideband_raw(ss[S_EGO_WB_LAMBDA] * sp.ego_wb_gain, sp.ego_wb_lsb,
                                    sp.ego_wb_offset, sp.ego_wb_raw_min,
                                    sp.ego_wb_raw_max) if sp.ego_wb_on != 0.0 else 0


# ---- packed entry points: the parameters as one float64 array ----------------------------------
# Unboxing a NamedTuple of 41 floats costs ~3 us per call from Python, an array ~0.2 us. A Python
# caller (the per-tick path) therefore passes ``np.array(params)``; njit callers pass the record.


@njit(cache=True)
def params_from_array(a: F64Array) -> SensorParams:
    """The :class:`SensorParams` record from ``np.array(params, dtype=float64)`` (field order)."""
    return SensorParams(
        a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12],
        a[13], a[14], a[15], a[16], a[17], a[18], a[19], a[20], a[21], a[22], a[23],
        a[24], a[25], a[26], a[27], a[28], a[29], a[30], a[31], a[32], a[33], a[34],
        a[35], a[36], a[37], a[38], a[39], a[40], a[41], a[42], a[43], a[44], a[45], a[46],
        a[47]
    )


@njit(cache=True)
def sensor_step_packed(ss: F64Array, sp_a: F64Array, y: F64Array, dt_s: float) -> None:
    """:func:`sensor_step` with the parameters as a float64 array (see :func:`params_from_array`)."""
    sensor_step(ss, params_from_array(sp_a), y, dt_s)


@njit(cache=True)
def sensor_reset_packed(ss: F64Array, sp_a: F64Array, y: F64Array) -> None:
    """:func:`sensor_reset` with the parameters as a float64 array."""
    sensor_reset(ss, params_from_array(sp_a), y)


@njit(cache=True)
def measured_values(counts: I64Array, sp: SensorParams, out: F64Array) -> None:
    """The raw values as the ECU decodes them (DBC factor and offset), index M_*: MAP kPa, MAF g/s,
    speed rpm, TPS deg, and the EGO as sent (V, or the wideband lambda/AFR). The same float
    operations as :meth:`SensorModel.values`."""
    out[M_MAP_KPA] = sp.map_p_lo_kpa + (counts[C_MAP] * sp.q_map_v - sp.map_v_lo_v) / sp.map_v_per_kpa
    out[M_MAF_G_S] = counts[C_MAF] * sp.maf_lsb_g_s
    out[M_SPEED_RPM] = counts[C_SPEED] * sp.speed_lsb_rpm
    out[M_TPS_DEG] = (
        sp.tps_angle_lo_deg + (counts[C_TPS] * sp.q_tps_v - sp.tps_v_lo_v) / sp.tps_v_per_deg
    )
    if sp.ego_wb_on != 0.0:
        out[M_EGO] = counts[C_EGO_WB] * sp.ego_wb_lsb + sp.ego_wb_offset
    else:
        out[M_EGO] = counts[C_EGO] * sp.q_ego_v


@njit(cache=True)
def adc_sample_packed(
    ss: F64Array, sp_a: F64Array, noise_lsb: F64Array, counts: I64Array, measured: F64Array
) -> None:
    """:func:`adc_counts` and then :func:`measured_values` in one call (the per-frame path)."""
    sp = params_from_array(sp_a)
    adc_counts(ss, sp, noise_lsb, counts)
    measured_values(counts, sp, measured)

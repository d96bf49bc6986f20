"""Index constants of the reference ECU's flat arrays: state, inputs, outputs, calibration, tables.

The controller step (:func:`hil.ecu.kernel.ecu_step`) is an njit kernel on ``float64[::1]``
arrays; these constants name their slots, as :mod:`hil.engine.layout` does for the plant. The
input and output slots follow the field order of :class:`~hil.ecu.signals.EcuInputs` and
:class:`~hil.ecu.signals.EcuOutputs` (checked below), so a NamedTuple converts to and from an
array by position. Flags and the fault bits travel as exact floats (0.0/1.0, small integers).
Units are in the names.
"""

from __future__ import annotations

from typing import Final

from hil.ecu.signals import EcuInputs, EcuOutputs

# ---- controller state s: everything one step carries to the next ---------------------------------
S_FIRST: Final = 0  # 1.0 until the first step after power-on / reset (no previous time yet)
S_LAST_T_S: Final = 1  # controller time of the previous step, s
S_START_T_S: Final = 2  # controller time of the first step, s (the EGO enable delay runs from it)
S_FILM_G_S: Final = 3  # the film estimate mdot_fs1, g/s
S_EGO_INT: Final = 4  # the EGO trim's integral term (multiplier - 1)
S_EGO_TRANSIENT_T_S: Final = 5  # time of the latest throttle transient, s (-inf: none yet)
S_TPS_FILT_DEG: Final = 6  # low-pass filtered throttle position, deg
S_IDLE_INT_PCT: Final = 7  # the idle PI's integral term, % IAC
S_IAC_PCT: Final = 8  # the IAC command of the previous step, % (the dashpot's memory)
S_REV_CUT: Final = 9  # 1.0 while the rev limiter cuts fuel (hysteresis memory)
N_STATE: Final = 10

# ---- inputs i: EcuInputs in field order -----------------------------------------------------------
I_SPEED_RPM: Final = 0
I_MAP_KPA: Final = 1
I_MAF_G_S: Final = 2
I_THROTTLE_DEG: Final = 3
I_MAF_V: Final = 4
I_EGO_V: Final = 5
I_EGO_LAMBDA: Final = 6  # the wideband EGO (C_EGO_WIDEBAND), lambda
I_MANIFOLD_TEMP_DEGC: Final = 7
I_COOLANT_TEMP_DEGC: Final = 8
I_AMBIENT_TEMP_DEGC: Final = 9
I_BARO_KPA: Final = 10
I_ENGINE1_AGE_S: Final = 11
I_ENGINE2_AGE_S: Final = 12
N_IN: Final = 13

# ---- outputs o: EcuOutputs in field order ---------------------------------------------------------
O_PULSE_WIDTH_MS: Final = 0
O_SPARK_ADV_DEG: Final = 1
O_SOI_TO_IVC_DEG: Final = 2
O_EGR_PCT: Final = 3
O_IAC_PCT: Final = 4
O_AIR_G_S: Final = 5
O_FUEL_DESIRED_G_S: Final = 6
O_FUEL_CMD_G_S: Final = 7
O_FUEL_PER_PULSE_MG: Final = 8
O_FILM_EST_G_S: Final = 9
O_EGO_MULTIPLIER: Final = 10
O_IDLE_ACTIVE: Final = 11  # 0.0 / 1.0
O_EGO_ACTIVE: Final = 12  # 0.0 / 1.0
O_FUEL_CUT: Final = 13  # 0.0 / 1.0
O_FAULTS: Final = 14  # the FAULT_* bits as an exact float
N_OUT: Final = 15
#: the output slots holding a bool (the rest are floats, O_FAULTS an int)
O_BOOLS: Final = (O_IDLE_ACTIVE, O_EGO_ACTIVE, O_FUEL_CUT)

# ---- calibration scalars c: EcuCalibration flattened (flags 0.0/1.0) ----------------------------
C_PERIOD_S: Final = 0
C_SPEED_DENSITY: Final = 1  # 1.0: fuel_mode "speed-density", 0.0: "ams"
C_SD_C1: Final = 2  # speed_density_c1, kg K/(kPa rad)
C_CYLINDERS: Final = 3
C_TARGET_AF: Final = 4
C_MIN_SPEED_RPM: Final = 5
C_REV_LIMIT_RPM: Final = 6
C_REV_LIMIT_HYSTERESIS_RPM: Final = 7
C_TRANSIENT_ENABLED: Final = 8
C_FAST_FRACTION: Final = 9  # eps estimate
C_SLOW_TAU_S: Final = 10  # tau_f estimate
C_INJECTOR_TABLE: Final = 11  # 1.0: injector_model "table", 0.0: "linear"
C_INJECTOR_FLOW_G_S: Final = 12
C_INJECTOR_DEAD_TIME_MS: Final = 13
C_INJ_LAST_MG: Final = 14  # the inverse injector table's last fuel breakpoint, mg
C_INJ_LAST_MS: Final = 15  # ... and its pulse width, ms
C_INJ_LAST_MS_PER_MG: Final = 16  # the table's last slope, used beyond it
C_MAX_PULSE_WIDTH_MS: Final = 17
C_MAX_DUTY: Final = 18
C_SOI_TO_IVC_DEG: Final = 19
C_MIN_ADVANCE_DEG: Final = 20
C_MAX_ADVANCE_DEG: Final = 21
C_EGR_OFF: Final = 22  # 1.0 when the EGR schedule is all zero
C_EGO_ENABLED: Final = 23
C_EGO_SWITCH_V: Final = 24
C_EGO_PROPORTIONAL: Final = 25
C_EGO_INTEGRAL_PER_S: Final = 26
C_EGO_INTEGRAL_LIMIT: Final = 27
C_EGO_MIN_COOLANT_DEGC: Final = 28
C_EGO_MIN_SPEED_RPM: Final = 29
C_EGO_ENABLE_DELAY_S: Final = 30
C_EGO_MAX_THROTTLE_RATE_DEG_S: Final = 31
C_EGO_THROTTLE_FILTER_S: Final = 32
C_EGO_TRANSIENT_HOLD_S: Final = 33
C_IDLE_ENABLED: Final = 34
C_IDLE_TARGET_RPM: Final = 35
C_IDLE_THROTTLE_THRESHOLD_DEG: Final = 36
C_IDLE_FEED_FORWARD_PCT: Final = 37
C_IDLE_KP_PCT_PER_RPM: Final = 38
C_IDLE_KI_PCT_PER_RPM_S: Final = 39
C_IDLE_INTEGRAL_BAND_RPM: Final = 40
C_IDLE_MAX_CLOSE_RATE_PCT_S: Final = 41
C_IDLE_MIN_PCT: Final = 42
C_IDLE_MAX_PCT: Final = 43
C_IDLE_HOLD_PCT: Final = 44
C_TIMEOUT_S: Final = 45
# plausible ranges: low at the index, high at the index + 1
C_SPEED_RPM_RANGE: Final = 46
C_MAP_KPA_RANGE: Final = 48
C_MAF_G_S_RANGE: Final = 50
C_THROTTLE_DEG_RANGE: Final = 52
C_EGO_V_RANGE: Final = 54
C_MANIFOLD_TEMP_DEGC_RANGE: Final = 56
C_COOLANT_TEMP_DEGC_RANGE: Final = 58
C_DEFAULT_MANIFOLD_TEMP_DEGC: Final = 60
# the EGO trim on a wideband sensor (set by the node from the signal map: C_EGO_WIDEBAND)
C_EGO_WIDEBAND: Final = 61  # 1.0: the trim reads I_EGO_LAMBDA (proportional error), 0.0: I_EGO_V
C_EGO_STOICH_AFR: Final = 62
C_EGO_WB_KP: Final = 63  # fuel fraction per unit of relative A/F error
C_EGO_WB_KI_PER_S: Final = 64  # ... per second
C_EGO_LAMBDA_RANGE: Final = 65  # plausible range, low and high
N_CAL: Final = 67

# ---- tables: one float64 array of breakpoints and values, located by an int64 offsets array ------
T_VOLUMETRIC_EFFICIENCY: Final = 0  # 2-D on (speed_rpm, map_kpa)
T_INJECTOR_INVERSE: Final = 1  # 1-D: pulse width (ms) vs fuel per injection (mg)
T_MBT_SPARK: Final = 2  # 2-D on (speed_rpm, map_kpa), deg
T_EGR_SPARK_CORRECTION: Final = 3  # 1-D: spark correction (deg) vs EGR command (%)
T_EGR_SCHEDULE: Final = 4  # 2-D on (speed_rpm, map_kpa), %
N_TABLES: Final = 5
# per table, TB_STRIDE int64 slots in the offsets array, at offsets[table * TB_STRIDE + TB_*]:
TB_X: Final = 0  # start of the x breakpoints
TB_NX: Final = 1  # number of x breakpoints
TB_Y: Final = 2  # 1-D: start of the values; 2-D: start of the y breakpoints
TB_NY: Final = 3  # number of y breakpoints (1-D: the number of values, = NX)
TB_Z: Final = 4  # 2-D: start of the NX x NY values, row-major (x rows); 1-D: -1
TB_STRIDE: Final = 5

# the array layouts must follow the NamedTuples, field by field
assert len(EcuInputs._fields) == N_IN and EcuInputs._fields.index("engine2_age_s") == I_ENGINE2_AGE_S
assert len(EcuOutputs._fields) == N_OUT and EcuOutputs._fields.index("faults") == O_FAULTS
assert tuple(EcuOutputs._fields.index(f) for f in ("idle_active", "ego_active", "fuel_cut")) == O_BOOLS

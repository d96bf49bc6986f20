"""The reference ECU's control algorithms as one ``@njit`` step on flat arrays (no CAN, no clock).

:func:`ecu_step` is called every ``ecu.period_s`` with the latest sensor values (``inputs[I_*]``,
the :class:`~hil.ecu.signals.EcuInputs` fields in order) and the controller time; it updates the
controller state ``state[S_*]`` in place and writes the actuator commands and the variables behind
them into ``out[O_*]`` (the :class:`~hil.ecu.signals.EcuOutputs` fields in order). The calibration
arrives packed (:func:`hil.ecu.packed.pack_calibration`). The same inputs and times always give
the same outputs; :class:`hil.ecu.controller.ReferenceEcu` is the Python class in front of it.

Every float operation is written in the order of the former pure-Python controller (kept as the
test reference ``tests/ecu/reference_controller.py``), and the table look-ups are those of
:mod:`hil.lookup` operation for operation, so the outputs are bit-identical to it: no fast-math,
``min``/``max``/``_clamp`` with Python's NaN and signed-zero semantics spelled out. The numpy error
model makes a division by zero an ``inf``/``nan`` instead of an exception; the calibration checks
keep every divisor positive.

One step, in the order of the paper's Fig. 4 (input conditioning, algorithms, output conditioning):

1. **Input conditioning.** Each input is checked against its plausible range
   (``ecu.inputs.*``); an implausible value sets a fault bit and is clamped into the range. A frame
   older than ``ecu.inputs.timeout_s`` is stale: without a speed signal there is no fuel; without
   temperatures the EGO trim stops and speed-density uses a default manifold temperature.
2. **Fuel.** Air from the air-mass sensor (``ams``) or from speed-density,
   ``C1*w*eta_v(N, MAP)*MAP/Tman`` (docs/model.md G); desired fuel = air / target_af * EGO multiplier.
   Optional transient compensation inverts the wall film of Eqs. 2-6 with the ECU's own estimates
   eps and tau_f: ``mdot_fi = (mdot_f_desired - mdot_fs1_est)/eps``, the film estimate propagated
   over the ECU period exactly for a held command,
   ``mdot_fs1 <- mdot_fs1*a + (1 - a)*(1 - eps)*mdot_fi``, ``a = exp(-dt/tau_f)``.
   In steady state the film holds (1 - eps)*mdot_fi and the command equals the desired fuel; on a
   step of the desired fuel from f0 to f1 the command jumps to f0 + (f1 - f0)/eps and settles back
   to f1 with the time constant eps*tau_f.
3. **EGO trim.** A PI on the switching sensor's rich/lean state: while lean the multiplier ramps up
   at ``integral_per_s`` and jumps by ``proportional`` (the P term of a sign error); while rich
   the reverse. With the defaults (0.5 V switch point, 2 % jump, 4 %/s) and injectors flowing
   10 % more than the ECU believes, lockstep runs settle at a multiplier of ~0.91 (1/1.1 =
   0.909): at idle a mean port A/F of 14.63 (limit cycle ~13.9-15.2), at 2500 rpm part load
   14.62 (14.25-14.97) with the EGO swinging 0.26-0.76 V. (A 1 % jump gave a limit cycle too
   small to swing the sensor below 0.3 V at part load.) Enabled only
   when warm, running, settled after start and with no throttle transient (the rate of a 50 ms
   low-pass filtered TPS, so ADC noise is not a transient); otherwise the integrator is frozen
   (its learned value kept) and the P term dropped.
   With a **wideband** EGO (the signal map carries ``ego_lambda`` or ``ego_afr``; the node sets
   ``C_EGO_WIDEBAND``) the same PI works on the proportional error instead of a sign:
   ``e = lambda * stoich_afr / target_af - 1`` (the relative A/F error, lean positive), the
   integrator ramps at ``wideband_ki_per_s * e`` and the P term is ``wideband_kp * e``; the same
   enable conditions, limit and freeze. The lambda is conditioned against ``ecu.inputs.ego_lambda``.
   With kp = 0.2 and ki = 1.0/s (a PI zero at 5 rad/s, below the ~0.3 s of film, exhaust
   transport, mixing and sensor lag) the 10 % injector error of the narrowband case settles to
   the target A/F in lockstep within ~3 s, without the limit cycle.
4. **Spark** = sigma_MBT(N, MAP) + correction(EGR command), clamped to the ECU's advance limits.
5. **EGR** from its (N, MAP) schedule (all zero by default: off).
6. **Idle speed.** At closed throttle (TPS below ``idle.throttle_threshold_deg``) a PI on rpm drives
   the IAC around a feed-forward position, with the integrator clamped to the output range and
   conditional integration (it does not integrate further into a saturated output); otherwise the
   IAC holds ``idle.hold_pct`` (the paper's 52 counts). Default gains, from docs/model.md's idle point
   (700 rpm, 3.8 g/s, IAC 27 counts, Je = 0.10 kg m^2): the IAC table gives ~0.104 g/s per count
   = 0.166 g/s per %; indicated torque at idle is ~10.7 N m per g/s at fixed speed, plus ~4 N m per
   g/s from lower pumping and better efficiency at the higher MAP, so ~2.5 N m per % IAC. At fixed
   air the torque falls as 1/w (0.57 N m per rad/s) and pumping and friction add ~0.25, so the
   speed is damped by ~0.82 N m per rad/s: a DC gain of 3.0 rad/s (29 rpm) per % and a time
   constant Je/0.82 = 0.12 s. The manifold lags with ~0.22 s at 700 rpm (45 ms at 2500 rpm scaled
   with 1/(w*eta_v)), and the induction-to-power delay of 360 deg is 86 ms. For that plant,
   kp = 0.05 %/rpm and ki = 0.08 %/(rpm s) would give a crossover near 4 rad/s with ~60 deg of
   phase margin. In lockstep with the plant (io sensors, 20 N m load step at idle) that was
   underdamped: the torque also lags through the wall film (the fuel follows the metered air, the
   port fuel follows the film) and the speed dip lengthens every crank-angle delay. The defaults
   are therefore kp = 0.04 %/rpm, ki = 0.06 %/(rpm s), integrating only within 300 rpm of the
   target. The IAC closes at most 10 %/s (a dashpot; opening is immediate): slamming it shut from
   the 52-count hold position at 1160 rpm cuts the air faster than the wall film can follow, and
   the engine stalls rich (speed-density, or with transient compensation). Measured in lockstep
   (AMS, from the 1160 rpm hold-position trim): inside 700 +- 50 rpm 1.6 s after the start, idle
   693-702 rpm, the 20 N m step dips to ~470 rpm and is back inside +- 50 rpm 1.6 s later, with
   ~8 % more IAC (the estimate above). A smaller dip needs a load feed-forward (an A/C request
   signal), not more gain; a spark reserve buys little here, SI(-10 deg) is still 0.975.
7. **Output conditioning.** Fuel per injection ``m = mdot_fi*4*pi/(w*ncyl)``, pulse width
   ``m/q_inj + dead time`` or, with ``injector.model: table``, the inverse of the ECU's own
   injector table (ballistic region included; no pulse when m = 0), limited by
   ``max_pulse_width_ms`` and by ``max_duty`` of the 720 deg cycle; SOI-to-IVC from the
   calibration; every command clamped.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hil.ecu import layout as lay
from hil.ecu.signals import (
    FAULT_ECT,
    FAULT_EGO,
    FAULT_ENGINE1_STALE,
    FAULT_ENGINE2_STALE,
    FAULT_MAF,
    FAULT_MAP,
    FAULT_MAT,
    FAULT_SPEED,
    FAULT_TPS,
)
from hil.ecu.tables import lookup1d, lookup2d

_RPM_TO_RAD_S = math.pi / 30.0
_ZERO_C_K = 273.15


# ---- scalar helpers with Python's semantics --------------------------------------------------------
# (scalar arguments only, so LLVM inlines them; Numba's IR inlining would re-run its passes on a
# copy at each of their 15 call sites)
@njit(cache=True, error_model="numpy")
def _clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]``; NaN becomes ``lo``."""
    if x >= lo:
        return x if x <= hi else hi
    return lo


@njit(cache=True, error_model="numpy")
def _max2(a: float, b: float) -> float:
    """Python's ``max(a, b)``: ``b`` only if ``b > a`` (so a NaN ``a`` and -0.0 vs 0.0 stay ``a``)."""
    return b if b > a else a


@njit(cache=True, error_model="numpy")
def _min3(a: float, b: float, c: float) -> float:
    """Python's ``min(a, b, c)``: the running result is replaced only by a strictly smaller one."""
    r = a
    if b < r:
        r = b
    if c < r:
        r = c
    return r


@njit(cache=True, inline="always", error_model="numpy")
def _condition(value: float, cal: np.ndarray, at: int) -> tuple[float, bool]:
    """The value clamped into its plausible range ``cal[at], cal[at+1]``, and whether it was outside
    (or NaN)."""
    lo = cal[at]
    hi = cal[at + 1]
    if lo <= value <= hi:
        return value, False
    return _clamp(value, lo, hi), True


# ---- the step ---------------------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def _pulse_from_table(cal: np.ndarray, tables: np.ndarray, offsets: np.ndarray,
                      fuel_mg: float) -> float:
    """Pulse width (ms) for a fuel mass per injection through the inverse injector table."""
    last_mg = cal[lay.C_INJ_LAST_MG]
    if fuel_mg <= last_mg:
        return lookup1d(tables, offsets, lay.T_INJECTOR_INVERSE, fuel_mg)
    return cal[lay.C_INJ_LAST_MS] + (fuel_mg - last_mg) * cal[lay.C_INJ_LAST_MS_PER_MG]


@njit(cache=True, inline="always", error_model="numpy")
def _idle_step(state: np.ndarray, cal: np.ndarray, speed_rpm: float, dt: float) -> float:
    """One step of the idle PI; returns the IAC command in % (before the closing-rate limit)."""
    error_rpm = cal[lay.C_IDLE_TARGET_RPM] - speed_rpm
    ff = cal[lay.C_IDLE_FEED_FORWARD_PCT]
    min_pct = cal[lay.C_IDLE_MIN_PCT]
    max_pct = cal[lay.C_IDLE_MAX_PCT]
    p_pct = cal[lay.C_IDLE_KP_PCT_PER_RPM] * error_rpm
    unsat = ff + p_pct + state[lay.S_IDLE_INT_PCT]
    floor_pct = _max2(min_pct, state[lay.S_IAC_PCT] - cal[lay.C_IDLE_MAX_CLOSE_RATE_PCT_S] * dt)
    # conditional integration: never integrate further into a saturated or rate-limited
    # output, and only near the target (a run-down from a high speed would otherwise wind
    # the integral down and make the engine undershoot the target)
    if abs(error_rpm) <= cal[lay.C_IDLE_INTEGRAL_BAND_RPM] and not (
            (unsat >= max_pct and error_rpm > 0.0)
            or (unsat <= floor_pct and error_rpm < 0.0)):
        state[lay.S_IDLE_INT_PCT] = _clamp(
            state[lay.S_IDLE_INT_PCT] + cal[lay.C_IDLE_KI_PCT_PER_RPM_S] * error_rpm * dt,
            min_pct - ff, max_pct - ff)
    return _clamp(ff + p_pct + state[lay.S_IDLE_INT_PCT], min_pct, max_pct)


@njit(cache=True, error_model="numpy")
def ecu_step(state: np.ndarray, cal: np.ndarray, tables: np.ndarray, offsets: np.ndarray,
             inputs: np.ndarray, out: np.ndarray, t_s: float) -> None:
    """Run one controller step at controller time ``t_s`` on the latest ``inputs``.

    The integration step is ``t_s`` minus the previous call's time, limited to
    ``[0, 4*period_s]`` (``period_s`` on the first call), so a repeated time integrates nothing
    and a long pause does not wind anything up.

    Parameters
    ----------
    state : ndarray(float64, ndim=1), shape (N_STATE,)
        Controller state ``S_*`` (:mod:`hil.ecu.layout`), updated in place; see
        :func:`reset_state`.
    cal : ndarray(float64, ndim=1), shape (N_CAL,)
        Calibration scalars ``C_*`` from :func:`hil.ecu.packed.pack_calibration`.
    tables : ndarray(float64, ndim=1)
        Every table's breakpoints and values, located by ``offsets``.
    offsets : ndarray(int64, ndim=1), shape (N_TABLES*TB_STRIDE,)
        Where each ``T_*`` table sits in ``tables``.
    inputs : ndarray(float64, ndim=1), shape (N_IN,)
        Sensor values ``I_*`` in engineering units (rpm, kPa, g/s, deg, V, lambda, degC) and the two
        frame ages in s (``inf`` before the first frame).
    out : ndarray(float64, ndim=1), shape (N_OUT,)
        Written with the outputs ``O_*`` (ms, deg, %, g/s, mg; flags 0.0/1.0, the fault bits as
        an exact float).
    t_s : float
        Controller time, s.

    Notes
    -----
    Jit-compiled by Numba; allocates nothing.
    """
    if state[lay.S_FIRST] != 0.0:
        dt = cal[lay.C_PERIOD_S]
        state[lay.S_START_T_S] = t_s
        first = True
    else:
        dt = _clamp(t_s - state[lay.S_LAST_T_S], 0.0, 4.0 * cal[lay.C_PERIOD_S])
        first = False
    state[lay.S_FIRST] = 0.0
    state[lay.S_LAST_T_S] = t_s

    # ---- 1. input conditioning ------------------------------------------------------------
    faults = 0
    timeout_s = cal[lay.C_TIMEOUT_S]
    e1_stale = not inputs[lay.I_ENGINE1_AGE_S] <= timeout_s
    e2_stale = not inputs[lay.I_ENGINE2_AGE_S] <= timeout_s
    if e1_stale:
        faults |= FAULT_ENGINE1_STALE
    if e2_stale:
        faults |= FAULT_ENGINE2_STALE
    speed_rpm, bad_speed = _condition(inputs[lay.I_SPEED_RPM], cal, lay.C_SPEED_RPM_RANGE)
    if bad_speed:
        faults |= FAULT_SPEED
    map_kpa, bad = _condition(inputs[lay.I_MAP_KPA], cal, lay.C_MAP_KPA_RANGE)
    if bad:
        faults |= FAULT_MAP
    maf_g_s, bad = _condition(inputs[lay.I_MAF_G_S], cal, lay.C_MAF_G_S_RANGE)
    if bad:
        faults |= FAULT_MAF
    tps_deg, bad = _condition(inputs[lay.I_THROTTLE_DEG], cal, lay.C_THROTTLE_DEG_RANGE)
    if bad:
        faults |= FAULT_TPS
    wideband = cal[lay.C_EGO_WIDEBAND] != 0.0
    if wideband:
        ego_lambda, bad_ego = _condition(inputs[lay.I_EGO_LAMBDA], cal, lay.C_EGO_LAMBDA_RANGE)
        ego_v = 0.0
    else:
        ego_v, bad_ego = _condition(inputs[lay.I_EGO_V], cal, lay.C_EGO_V_RANGE)
        ego_lambda = 1.0
    if bad_ego:
        faults |= FAULT_EGO
    mat_degc, bad = _condition(inputs[lay.I_MANIFOLD_TEMP_DEGC], cal,
                               lay.C_MANIFOLD_TEMP_DEGC_RANGE)
    if bad:
        faults |= FAULT_MAT
    if bad or e2_stale:
        mat_degc = cal[lay.C_DEFAULT_MANIFOLD_TEMP_DEGC]
    ect_degc, bad_ect = _condition(inputs[lay.I_COOLANT_TEMP_DEGC], cal,
                                   lay.C_COOLANT_TEMP_DEGC_RANGE)
    if bad_ect:
        faults |= FAULT_ECT
    w_rad_s = speed_rpm * _RPM_TO_RAD_S

    # ---- 2. fuel cut: no usable speed signal, or the rev limiter ---------------------------
    rev_limit_rpm = cal[lay.C_REV_LIMIT_RPM]
    if speed_rpm > rev_limit_rpm:
        state[lay.S_REV_CUT] = 1.0
    elif speed_rpm < rev_limit_rpm - cal[lay.C_REV_LIMIT_HYSTERESIS_RPM]:
        state[lay.S_REV_CUT] = 0.0
    fuel_cut = (state[lay.S_REV_CUT] != 0.0 or e1_stale or bad_speed
                or speed_rpm < cal[lay.C_MIN_SPEED_RPM])

    # ---- 3. EGO trim ------------------------------------------------------------------------
    # throttle rate from a first-order filter, d(filt)/dt = (tps - filt)/tau: the raw
    # difference of two 10-bit samples 5 ms apart is 22 deg/s of noise alone
    ego_enabled = cal[lay.C_EGO_ENABLED] != 0.0
    filter_s = cal[lay.C_EGO_THROTTLE_FILTER_S]
    if first:
        state[lay.S_TPS_FILT_DEG] = tps_deg
    rate_deg_s = (tps_deg - state[lay.S_TPS_FILT_DEG]) / filter_s
    if abs(rate_deg_s) > cal[lay.C_EGO_MAX_THROTTLE_RATE_DEG_S]:
        state[lay.S_EGO_TRANSIENT_T_S] = t_s
    state[lay.S_TPS_FILT_DEG] += (tps_deg - state[lay.S_TPS_FILT_DEG]) * (
        1.0 - math.exp(-dt / filter_s))
    ego_active = (
        ego_enabled and not e2_stale and not bad_ego and not bad_ect and not fuel_cut
        and ect_degc >= cal[lay.C_EGO_MIN_COOLANT_DEGC]
        and speed_rpm >= cal[lay.C_EGO_MIN_SPEED_RPM]
        and t_s - state[lay.S_START_T_S] >= cal[lay.C_EGO_ENABLE_DELAY_S]
        and t_s - state[lay.S_EGO_TRANSIENT_T_S] >= cal[lay.C_EGO_TRANSIENT_HOLD_S]
    )
    if ego_active and wideband:
        limit = cal[lay.C_EGO_INTEGRAL_LIMIT]
        # the relative A/F error, lean positive -> more fuel, in proportion
        error = ego_lambda * cal[lay.C_EGO_STOICH_AFR] / cal[lay.C_TARGET_AF] - 1.0
        state[lay.S_EGO_INT] = _clamp(
            state[lay.S_EGO_INT] + cal[lay.C_EGO_WB_KI_PER_S] * error * dt, -limit, limit)
        offset = _clamp(state[lay.S_EGO_INT] + cal[lay.C_EGO_WB_KP] * error, -limit, limit)
    elif ego_active:
        limit = cal[lay.C_EGO_INTEGRAL_LIMIT]
        sign = 1.0 if ego_v < cal[lay.C_EGO_SWITCH_V] else -1.0  # lean -> more fuel
        state[lay.S_EGO_INT] = _clamp(
            state[lay.S_EGO_INT] + sign * cal[lay.C_EGO_INTEGRAL_PER_S] * dt, -limit, limit)
        offset = _clamp(state[lay.S_EGO_INT] + sign * cal[lay.C_EGO_PROPORTIONAL], -limit, limit)
    else:
        offset = state[lay.S_EGO_INT] if ego_enabled else 0.0
    ego_multiplier = 1.0 + offset

    # ---- 4. air and fuel --------------------------------------------------------------------
    if cal[lay.C_SPEED_DENSITY] == 0.0:
        air_g_s = maf_g_s
    else:
        eta_v = lookup2d(tables, offsets, lay.T_VOLUMETRIC_EFFICIENCY, speed_rpm, map_kpa)
        air_g_s = 1000.0 * cal[lay.C_SD_C1] * w_rad_s * eta_v * map_kpa / (mat_degc + _ZERO_C_K)
    fuel_desired_g_s = air_g_s / cal[lay.C_TARGET_AF] * ego_multiplier
    eps = cal[lay.C_FAST_FRACTION]
    if first:
        state[lay.S_FILM_G_S] = (1.0 - eps) * fuel_desired_g_s  # start in the film's steady state
    if fuel_cut:
        fuel_cmd_g_s = 0.0
    elif cal[lay.C_TRANSIENT_ENABLED] != 0.0:
        fuel_cmd_g_s = _max2((fuel_desired_g_s - state[lay.S_FILM_G_S]) / eps, 0.0)
    else:
        fuel_cmd_g_s = fuel_desired_g_s
    film_est_g_s = state[lay.S_FILM_G_S]
    decay = math.exp(-dt / cal[lay.C_SLOW_TAU_S])
    state[lay.S_FILM_G_S] = film_est_g_s * decay + (1.0 - decay) * (1.0 - eps) * fuel_cmd_g_s

    # ---- 5. output conditioning: fuel per injection -> pulse width ------------------------
    if w_rad_s > 0.0 and fuel_cmd_g_s > 0.0:
        cycle_ms = 4000.0 * math.pi / w_rad_s
        fuel_per_pulse_mg = fuel_cmd_g_s * cycle_ms / cal[lay.C_CYLINDERS]  # g/s * ms = mg
        # mg / (g/s) = ms
        if cal[lay.C_INJECTOR_TABLE] != 0.0:
            pulse_width_ms = _pulse_from_table(cal, tables, offsets, fuel_per_pulse_mg)
        else:
            pulse_width_ms = (fuel_per_pulse_mg / cal[lay.C_INJECTOR_FLOW_G_S]
                              + cal[lay.C_INJECTOR_DEAD_TIME_MS])
        pulse_width_ms = _min3(pulse_width_ms, cal[lay.C_MAX_PULSE_WIDTH_MS],
                               cal[lay.C_MAX_DUTY] * cycle_ms)
    else:
        fuel_per_pulse_mg = 0.0
        pulse_width_ms = 0.0

    # ---- 6. EGR and spark -------------------------------------------------------------------
    if cal[lay.C_EGR_OFF] != 0.0:
        egr_pct = 0.0
    else:
        egr_pct = _clamp(lookup2d(tables, offsets, lay.T_EGR_SCHEDULE, speed_rpm, map_kpa),
                         0.0, 100.0)
    spark_deg = (lookup2d(tables, offsets, lay.T_MBT_SPARK, speed_rpm, map_kpa)
                 + lookup1d(tables, offsets, lay.T_EGR_SPARK_CORRECTION, egr_pct))
    spark_deg = _clamp(spark_deg, cal[lay.C_MIN_ADVANCE_DEG], cal[lay.C_MAX_ADVANCE_DEG])

    # ---- 7. idle speed ----------------------------------------------------------------------
    idle_active = (cal[lay.C_IDLE_ENABLED] != 0.0
                   and tps_deg < cal[lay.C_IDLE_THROTTLE_THRESHOLD_DEG] and not e1_stale)
    if idle_active:
        iac_pct = _idle_step(state, cal, speed_rpm, dt)
    else:
        iac_pct = cal[lay.C_IDLE_HOLD_PCT]
    # the dashpot: the valve opens at once but closes at a limited rate, so a tip-out (or
    # the PI's first step far above target) does not cut the air faster than the wall film
    # can follow (a rich misfire and a stall otherwise); at power-on the valve is taken to
    # be at hold_pct, its parking position
    iac_pct = _max2(iac_pct, state[lay.S_IAC_PCT] - cal[lay.C_IDLE_MAX_CLOSE_RATE_PCT_S] * dt)
    state[lay.S_IAC_PCT] = iac_pct

    out[lay.O_PULSE_WIDTH_MS] = pulse_width_ms
    out[lay.O_SPARK_ADV_DEG] = spark_deg
    out[lay.O_SOI_TO_IVC_DEG] = cal[lay.C_SOI_TO_IVC_DEG]
    out[lay.O_EGR_PCT] = egr_pct
    out[lay.O_IAC_PCT] = iac_pct
    out[lay.O_AIR_G_S] = air_g_s
    out[lay.O_FUEL_DESIRED_G_S] = fuel_desired_g_s
    out[lay.O_FUEL_CMD_G_S] = fuel_cmd_g_s
    out[lay.O_FUEL_PER_PULSE_MG] = fuel_per_pulse_mg
    out[lay.O_FILM_EST_G_S] = film_est_g_s
    out[lay.O_EGO_MULTIPLIER] = ego_multiplier
    out[lay.O_IDLE_ACTIVE] = 1.0 if idle_active else 0.0
    out[lay.O_EGO_ACTIVE] = 1.0 if ego_active else 0.0
    out[lay.O_FUEL_CUT] = 1.0 if fuel_cut else 0.0
    out[lay.O_FAULTS] = float(faults)


def reset_state(state: np.ndarray, hold_pct: float) -> None:
    """Write the power-on state into ``state`` (``float64[N_STATE]``): no previous step, film and
    integrators at zero, no throttle transient seen, the IAC at its parking position ``hold_pct``."""
    state[:] = 0.0
    state[lay.S_FIRST] = 1.0
    state[lay.S_EGO_TRANSIENT_T_S] = -math.inf
    state[lay.S_IAC_PCT] = hold_pct

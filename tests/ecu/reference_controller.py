"""Test reference: the reference ECU's controller as it was in pure Python, kept verbatim.

Not shipped. :mod:`hil.ecu.kernel` reimplements this step as an njit kernel with the same
float operations in the same order; ``test_ecu_kernel.py`` checks that the two agree bit for
bit. The algorithms, their order and the tuning are documented there (the module docstring of
:mod:`hil.ecu.kernel`); only the code is kept here, plus the wideband EGO trim (``wideband_ego``),
written after the kernel's."""

from __future__ import annotations

import math

from hil.ecu.calibration import EcuCalibration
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
    EcuInputs,
    EcuOutputs,
)

_RPM_TO_RAD_S = math.pi / 30.0
_ZERO_C_K = 273.15


def _clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]``; NaN becomes ``lo``."""
    if x >= lo:
        return x if x <= hi else hi
    return lo


class ReferenceEcu:
    """The paper's baseline controller plus the usual production options (see the module doc).

    :param cal: the calibration, from :func:`hil.ecu.calibration_from_config`.
    """

    def __init__(self, cal: EcuCalibration, *, wideband_ego: bool = False) -> None:
        self.cal = cal
        self.wideband_ego = wideband_ego
        self._c1 = cal.speed_density_c1
        self._egr_off = cal.egr_schedule.is_zero()
        self._inj_table = cal.injector_model == "table"
        inv = cal.injector_inverse
        # beyond the table's longest pulse the injector is linear with its last slope
        self._inj_last_mg = inv.x[-1]
        self._inj_last_ms = inv.y[-1]
        self._inj_last_ms_per_mg = (inv.y[-1] - inv.y[-2]) / (inv.x[-1] - inv.x[-2])
        self.reset()

    def reset(self) -> None:
        """Forget all controller state (film estimate, integrators, timers), as at power-on."""
        self._last_t_s: float | None = None
        self._start_t_s = 0.0
        self._film_g_s = 0.0
        self._ego_int = 0.0
        self._ego_transient_t_s = -math.inf
        self._tps_filt_deg: float | None = None
        self._idle_int_pct = 0.0
        self._iac_pct = self.cal.idle.hold_pct
        self._rev_cut = False

    def step(self, inputs: EcuInputs, t_s: float) -> EcuOutputs:
        """Run one controller step at controller time ``t_s`` on the latest ``inputs``.

        The integration step is ``t_s`` minus the previous call's time, limited to
        ``[0, 4*period_s]`` (``period_s`` on the first call), so a repeated time integrates nothing
        and a long pause does not wind anything up.
        """
        cal = self.cal
        lim = cal.inputs
        if self._last_t_s is None:
            dt = cal.period_s
            self._start_t_s = t_s
        else:
            dt = _clamp(t_s - self._last_t_s, 0.0, 4.0 * cal.period_s)
        first = self._last_t_s is None
        self._last_t_s = t_s

        # ---- 1. input conditioning ------------------------------------------------------------
        faults = 0
        e1_stale = not inputs.engine1_age_s <= lim.timeout_s
        e2_stale = not inputs.engine2_age_s <= lim.timeout_s
        if e1_stale:
            faults |= FAULT_ENGINE1_STALE
        if e2_stale:
            faults |= FAULT_ENGINE2_STALE
        speed_rpm, bad = self._condition(inputs.speed_rpm, lim.speed_rpm)
        faults |= FAULT_SPEED if bad else 0
        map_kpa, bad = self._condition(inputs.map_kpa, lim.map_kpa)
        faults |= FAULT_MAP if bad else 0
        maf_g_s, bad = self._condition(inputs.maf_g_s, lim.maf_g_s)
        faults |= FAULT_MAF if bad else 0
        tps_deg, bad = self._condition(inputs.throttle_deg, lim.throttle_deg)
        faults |= FAULT_TPS if bad else 0
        if self.wideband_ego:
            ego_lambda, bad_ego = self._condition(inputs.ego_lambda, lim.ego_lambda)
            ego_v = 0.0
        else:
            ego_v, bad_ego = self._condition(inputs.ego_v, lim.ego_v)
            ego_lambda = 1.0
        faults |= FAULT_EGO if bad_ego else 0
        mat_degc, bad = self._condition(inputs.manifold_temp_degc, lim.manifold_temp_degc)
        faults |= FAULT_MAT if bad else 0
        if bad or e2_stale:
            mat_degc = lim.default_manifold_temp_degc
        ect_degc, bad_ect = self._condition(inputs.coolant_temp_degc, lim.coolant_temp_degc)
        faults |= FAULT_ECT if bad_ect else 0
        w_rad_s = speed_rpm * _RPM_TO_RAD_S

        # ---- 2. fuel cut: no usable speed signal, or the rev limiter ---------------------------
        if speed_rpm > cal.rev_limit_rpm:
            self._rev_cut = True
        elif speed_rpm < cal.rev_limit_rpm - cal.rev_limit_hysteresis_rpm:
            self._rev_cut = False
        fuel_cut = (
            self._rev_cut or e1_stale or bool(faults & FAULT_SPEED)
            or speed_rpm < cal.min_speed_rpm
        )

        # ---- 3. EGO trim ------------------------------------------------------------------------
        # throttle rate from a first-order filter, d(filt)/dt = (tps - filt)/tau: the raw
        # difference of two 10-bit samples 5 ms apart is 22 deg/s of noise alone
        ego = cal.ego
        if self._tps_filt_deg is None:
            self._tps_filt_deg = tps_deg
        rate_deg_s = (tps_deg - self._tps_filt_deg) / ego.throttle_filter_s
        if abs(rate_deg_s) > ego.max_throttle_rate_deg_s:
            self._ego_transient_t_s = t_s
        self._tps_filt_deg += (tps_deg - self._tps_filt_deg) * (
            1.0 - math.exp(-dt / ego.throttle_filter_s))
        ego_active = (
            ego.enabled and not e2_stale and not bad_ego and not bad_ect and not fuel_cut
            and ect_degc >= ego.min_coolant_degc and speed_rpm >= ego.min_speed_rpm
            and t_s - self._start_t_s >= ego.enable_delay_s
            and t_s - self._ego_transient_t_s >= ego.transient_hold_s
        )
        if ego_active and self.wideband_ego:
            error = ego_lambda * ego.stoich_afr / cal.target_af - 1.0
            self._ego_int = _clamp(self._ego_int + ego.wideband_ki_per_s * error * dt,
                                   -ego.integral_limit, ego.integral_limit)
            offset = _clamp(self._ego_int + ego.wideband_kp * error,
                            -ego.integral_limit, ego.integral_limit)
        elif ego_active:
            sign = 1.0 if ego_v < ego.switch_voltage_v else -1.0  # lean -> more fuel
            self._ego_int = _clamp(self._ego_int + sign * ego.integral_per_s * dt,
                                   -ego.integral_limit, ego.integral_limit)
            offset = _clamp(self._ego_int + sign * ego.proportional,
                            -ego.integral_limit, ego.integral_limit)
        else:
            offset = self._ego_int if ego.enabled else 0.0
        ego_multiplier = 1.0 + offset

        # ---- 4. air and fuel --------------------------------------------------------------------
        if cal.fuel_mode == "ams":
            air_g_s = maf_g_s
        else:
            eta_v = cal.volumetric_efficiency(speed_rpm, map_kpa)
            air_g_s = 1000.0 * self._c1 * w_rad_s * eta_v * map_kpa / (mat_degc + _ZERO_C_K)
        fuel_desired_g_s = air_g_s / cal.target_af * ego_multiplier
        eps = cal.fast_fraction
        if first:
            self._film_g_s = (1.0 - eps) * fuel_desired_g_s  # start in the film's steady state
        if fuel_cut:
            fuel_cmd_g_s = 0.0
        elif cal.transient_enabled:
            fuel_cmd_g_s = max((fuel_desired_g_s - self._film_g_s) / eps, 0.0)
        else:
            fuel_cmd_g_s = fuel_desired_g_s
        film_est_g_s = self._film_g_s
        decay = math.exp(-dt / cal.slow_tau_s)
        self._film_g_s = self._film_g_s * decay + (1.0 - decay) * (1.0 - eps) * fuel_cmd_g_s

        # ---- 5. output conditioning: fuel per injection -> pulse width ------------------------
        if w_rad_s > 0.0 and fuel_cmd_g_s > 0.0:
            cycle_ms = 4000.0 * math.pi / w_rad_s
            fuel_per_pulse_mg = fuel_cmd_g_s * cycle_ms / cal.cylinders  # g/s * ms = mg
            # mg / (g/s) = ms
            if self._inj_table:
                pulse_width_ms = self._pulse_from_table(fuel_per_pulse_mg)
            else:
                pulse_width_ms = (fuel_per_pulse_mg / cal.injector_flow_g_s
                                  + cal.injector_dead_time_ms)
            pulse_width_ms = min(pulse_width_ms, cal.max_pulse_width_ms, cal.max_duty * cycle_ms)
        else:
            fuel_per_pulse_mg = 0.0
            pulse_width_ms = 0.0

        # ---- 6. EGR and spark -------------------------------------------------------------------
        egr_pct = 0.0 if self._egr_off else _clamp(cal.egr_schedule(speed_rpm, map_kpa), 0.0, 100.0)
        spark_deg = cal.mbt_spark(speed_rpm, map_kpa) + cal.egr_spark_correction(egr_pct)
        spark_deg = _clamp(spark_deg, cal.min_advance_deg, cal.max_advance_deg)

        # ---- 7. idle speed ----------------------------------------------------------------------
        idle = cal.idle
        idle_active = idle.enabled and tps_deg < idle.throttle_threshold_deg and not e1_stale
        if idle_active:
            iac_pct = self._idle_step(speed_rpm, dt)
        else:
            iac_pct = idle.hold_pct
        # the dashpot: the valve opens at once but closes at a limited rate, so a tip-out (or
        # the PI's first step far above target) does not cut the air faster than the wall film
        # can follow (a rich misfire and a stall otherwise); at power-on the valve is taken to
        # be at hold_pct, its parking position
        iac_pct = max(iac_pct, self._iac_pct - idle.max_close_rate_pct_s * dt)
        self._iac_pct = iac_pct

        return EcuOutputs(
            pulse_width_ms=pulse_width_ms,
            spark_adv_deg=spark_deg,
            soi_to_ivc_deg=cal.soi_to_ivc_deg,
            egr_pct=egr_pct,
            iac_pct=iac_pct,
            air_g_s=air_g_s,
            fuel_desired_g_s=fuel_desired_g_s,
            fuel_cmd_g_s=fuel_cmd_g_s,
            fuel_per_pulse_mg=fuel_per_pulse_mg,
            film_est_g_s=film_est_g_s,
            ego_multiplier=ego_multiplier,
            idle_active=idle_active,
            ego_active=ego_active,
            fuel_cut=fuel_cut,
            faults=faults,
        )

    def _pulse_from_table(self, fuel_mg: float) -> float:
        """Pulse width (ms) for a fuel mass per injection through the inverse injector table."""
        if fuel_mg <= self._inj_last_mg:
            return self.cal.injector_inverse(fuel_mg)
        return self._inj_last_ms + (fuel_mg - self._inj_last_mg) * self._inj_last_ms_per_mg

    @staticmethod
    def _condition(value: float, limits: tuple[float, float]) -> tuple[float, bool]:
        """The value clamped into its plausible range, and whether it was outside (or NaN)."""
        lo, hi = limits
        if lo <= value <= hi:
            return value, False
        return _clamp(value, lo, hi), True

    def _idle_step(self, speed_rpm: float, dt: float) -> float:
        """One step of the idle PI; returns the IAC command in % (before the closing-rate limit)."""
        idle = self.cal.idle
        error_rpm = idle.target_rpm - speed_rpm
        ff = idle.feed_forward_pct
        p_pct = idle.kp_pct_per_rpm * error_rpm
        unsat = ff + p_pct + self._idle_int_pct
        floor_pct = max(idle.min_pct, self._iac_pct - idle.max_close_rate_pct_s * dt)
        # conditional integration: never integrate further into a saturated or rate-limited
        # output, and only near the target (a run-down from a high speed would otherwise wind
        # the integral down and make the engine undershoot the target)
        if abs(error_rpm) <= idle.integral_band_rpm and not (
                (unsat >= idle.max_pct and error_rpm > 0.0)
                or (unsat <= floor_pct and error_rpm < 0.0)):
            self._idle_int_pct = _clamp(self._idle_int_pct + idle.ki_pct_per_rpm_s * error_rpm * dt,
                                        idle.min_pct - ff, idle.max_pct - ff)
        return _clamp(ff + p_pct + self._idle_int_pct, idle.min_pct, idle.max_pct)

    @property
    def idle_integrator_pct(self) -> float:
        """The idle PI's integral term, % of IAC travel."""
        return self._idle_int_pct

    @property
    def ego_integrator(self) -> float:
        """The EGO trim's integral term (multiplier - 1 without the P jump)."""
        return self._ego_int
